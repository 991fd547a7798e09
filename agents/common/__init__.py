"""What every job of ``agents`` shares: atomic file writes and output-path checks (:mod:`.paths`)."""
