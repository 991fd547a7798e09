"""What every job of ``agents`` shares: atomic file writes and output-path checks (:mod:`.paths`), the
one JSON rule (:mod:`.jsonable`), the end-reason label (:mod:`.end_reason`), the paper's Sec. V
constants (:mod:`.paper`) and small text helpers (:mod:`.text`)."""
