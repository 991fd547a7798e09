"""The training distribution and the held-out evaluation sets, shared by every learner and tuner.

``vfl train`` (learned followers) and ``vfl tune`` (tuned baselines) draw their scenarios only from
:func:`sample_scenarios`; ``vfl evaluate`` scores on :data:`HELD_OUT_MANEUVERS` and
:data:`HELD_OUT_SLOTS`, which no training or tuning scenario contains (:func:`check_training` is the
guard both call before they build an env).

A training scenario is one env config: a :class:`~vfl_env.sim.maneuvers.RandomManeuver` leader (smooth
random speed and turn rate; its speed band, turn-rate bound and bandwidth drawn per scenario), a slot
drawn uniformly from the usable annulus sector (separation :data:`SEPARATION_RANGE`, bearing within
:data:`BEARING_LIMIT` of straight ahead) outside discs of radius :data:`EXCLUSION_RADIUS` around every
held-out slot, a control period from :data:`TRAIN_DTS`, pixel noise and marker dropout drawn from
:data:`NOISE_RANGE` and :data:`DROPOUT_RANGE`, and a start spread that includes heading errors.

Domain randomisation over the reality gap is off by default (the default draw is unchanged, bit for
bit): ``sample_scenarios(n, seed, gap={"latency_steps": (0, 4), "actuator_tau": (0, 0.3)})`` also
draws each named env keyword of :data:`GAP_RANGE_KEYWORDS` uniformly within its ``(low, high)`` per
scenario (integers for the latency keywords; one value for both channels of a ``(v, w)`` keyword),
from a stream of its own, so the leader, slot, ``dt``, noise and dropout of a seed stay the same;
:data:`GAP_RANGES` is the range of issue 19's robustness sweeps (:func:`check_gap` says what is allowed).

>>> s = sample_scenarios(3, seed=0)
>>> len(s), all(not is_held_out_slot(x.desired) for x in s)
(3, True)
>>> check_training(s[0].config())
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.common.paper import PAPER_SLOT
from vfl_env.sim.maneuvers import RandomManeuver

__all__ = ["TEST_SEED", "in_distribution_draws", "expand_test_maneuvers", "expand_test_slots",
           "HELD_OUT_MANEUVERS", "HELD_OUT_SLOTS", "PAPER_SLOT", "EXCLUSION_RADIUS", "SEPARATION_RANGE",
           "BEARING_LIMIT", "TRAIN_DTS", "NOISE_RANGE", "DROPOUT_RANGE", "SPEED_RANGE", "Scenario",
           "sample_scenarios", "sample_slot", "is_held_out_slot", "check_training", "check_mix",
           "RANDOM_LEADER", "TRAIN_GROUPS", "GAP_RANGE_KEYWORDS", "GAP_RANGES", "check_gap"]

#: named maneuvers never seen in training or tuning (evaluation only)
HELD_OUT_MANEUVERS = ("paper", "weave", "figure_eight", "stop_and_go")
#: the paper's Sec. V slot (:data:`agents.common.paper.PAPER_SLOT`, the env default) is held out of
#: training too
#: slots never seen in training or tuning: the paper's, one on the other side, one far, one behind
HELD_OUT_SLOTS = (PAPER_SLOT, (1.0, -1.0), (2.5, 1.5), (2.0, -0.5))
#: no training slot lies within this image-plane distance of a held-out slot
EXCLUSION_RADIUS = 0.3
#: training slots: separation |p*| (image plane) and bearing |atan2(x2*, x1*)| (rad)
SEPARATION_RANGE = (0.9, 3.0)
BEARING_LIMIT = math.radians(70.0)
#: control periods (s) seen in training; evaluation also uses others
TRAIN_DTS = (0.04, 0.05, 0.0625)
#: pixel noise std (px) and marker dropout probability, uniform per scenario
NOISE_RANGE = (0.0, 2.0)
DROPOUT_RANGE = (0.0, 0.05)
#: the leader's speed (m/s) stays inside this band in every training scenario
SPEED_RANGE = (0.2, 1.8)
#: the name of the random leader of the default distribution in a maneuver mix
RANDOM_LEADER = "random"
#: the reality-gap env keywords the distribution can draw (``sample_scenarios(gap=...)``); the first two
#: are integers (steps), the ``(v, w)`` ones get one value for both channels
GAP_RANGE_KEYWORDS = ("latency_steps", "latency_jitter", "actuator_tau", "accel_max", "slip_std",
                      "calibration_error")
_INTEGER_GAP = ("latency_steps", "latency_jitter")
#: the ranges of the robustness sweeps (docs/benchmark/robustness): latency 0-4 steps, actuator lag
#: 0-0.3 s, slip 0-10 %, calibration error 0-10 %
GAP_RANGES = {"latency_steps": (0, 4), "actuator_tau": (0.0, 0.3), "slip_std": (0.0, 0.1),
              "calibration_error": (0.0, 0.1)}

#: The formation trainers' groups before 0.3.0 (``vfl train --env formation`` and the RLlib backend):
#: ``(leader maneuver, slot, pixel noise std)`` per group, applied as the maneuver and the noise only, so
#: that every link sat at the formation's default slot, the paper's (:data:`PAPER_SLOT`), which is held
#: out.  No trainer uses them now: both draw from :func:`sample_scenarios`, as the single follower does
#: (:func:`agents.training.build.formation_scenarios`); kept so that code naming them still imports.
TRAIN_GROUPS: tuple[tuple[RandomManeuver, tuple[float, float], float], ...] = (
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), PAPER_SLOT, 0.0),
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), PAPER_SLOT, 1.0),
    (RandomManeuver(speed_range=(0.2, 0.9), max_turn_rate=0.4), PAPER_SLOT, 0.5),
    (RandomManeuver(speed_range=(0.9, 1.6), max_turn_rate=0.4), PAPER_SLOT, 2.0),
    (RandomManeuver(speed_range=(0.5, 1.2), max_turn_rate=0.8, max_frequency=0.25), PAPER_SLOT, 1.0),
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), (1.5, -1.0), 0.0),
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), (2.0, 0.0), 1.0),
    (RandomManeuver(speed_range=(0.4, 1.2), max_turn_rate=0.6, max_frequency=0.3), (1.2, 1.2), 0.5),
)


@dataclass(frozen=True)
class Scenario:
    """One training env: leader maneuver, slot, control period, noise, dropout, start spread."""

    maneuver: Any
    """a :class:`~vfl_env.sim.maneuvers.RandomManeuver`, or a maneuver of a user-set mix"""
    desired: tuple[float, float]
    dt: float
    noise_std: float
    dropout: float
    start_spread: tuple[float, float, float] = (0.4, 0.4, 0.6)
    gap: tuple[tuple[str, float], ...] = field(default=(), repr=False)
    """the reality-gap env keywords drawn for this scenario, ``((name, value), ...)``; () when off"""

    def config(self) -> dict[str, Any]:
        """The env keywords of this scenario (add the observation keywords yourself)."""
        return {"maneuver": self.maneuver, "desired": self.desired, "dt": self.dt,
                "noise_std": self.noise_std, "dropout": self.dropout, "start_spread": self.start_spread,
                **dict(self.gap)}


_scenario_repr = Scenario.__repr__


def _repr_with_gap(self: Scenario) -> str:  # the repr of a scenario without a gap stays as it was
    text = _scenario_repr(self)
    return text if not self.gap else f"{text[:-1]}, gap={self.gap!r})"


Scenario.__repr__ = _repr_with_gap


def is_held_out_slot(slot: Any) -> bool:
    """Whether ``slot`` lies within :data:`EXCLUSION_RADIUS` of a held-out slot."""
    p = np.asarray(slot, dtype=float).reshape(-1, 2)
    held = np.asarray(HELD_OUT_SLOTS)
    return bool(np.any(np.linalg.norm(p[:, None, :] - held[None], axis=-1) < EXCLUSION_RADIUS))


def sample_slot(rng: np.random.Generator) -> tuple[float, float]:
    """A slot uniform over the training annulus sector, away from every held-out slot."""
    lo, hi = SEPARATION_RANGE
    while True:
        r = math.sqrt(rng.uniform(lo * lo, hi * hi))  # uniform in area
        bearing = rng.uniform(-BEARING_LIMIT, BEARING_LIMIT)
        slot = (round(r * math.cos(bearing), 6), round(r * math.sin(bearing), 6))
        if not is_held_out_slot(slot):
            return slot


def _maneuver(rng: np.random.Generator) -> RandomManeuver:
    lo, hi = SPEED_RANGE
    centre = rng.uniform(lo + 0.2, hi - 0.2)
    half = rng.uniform(0.1, 0.4)
    band = (round(max(lo, centre - half), 4), round(min(hi, centre + half), 4))
    return RandomManeuver(speed_range=band, max_turn_rate=round(rng.uniform(0.2, 0.8), 4),
                          max_frequency=round(rng.uniform(0.08, 0.3), 4))


def check_mix(maneuvers: Any, weights: Any = None) -> tuple[list[Any], np.ndarray]:
    """``(maneuvers, probabilities)`` of a maneuver mix; ``ValueError`` naming what is wrong.

    ``maneuvers``: a non-empty list of :data:`RANDOM_LEADER` or env maneuvers (names, objects,
    callables), no held-out name; ``weights``: None (equal) or one positive finite number each."""
    if isinstance(maneuvers, (str, bytes)) or not isinstance(maneuvers, (list, tuple)) or not maneuvers:
        raise ValueError(f"maneuvers must be a non-empty list, got {maneuvers!r}")
    items = list(maneuvers)
    for m in items:
        if isinstance(m, str) and m in HELD_OUT_MANEUVERS:
            raise ValueError(f"maneuver {m!r} is held out: training and tuning may not use it")
    names = [m for m in items if isinstance(m, str)]
    if len(set(names)) != len(names):
        raise ValueError(f"maneuvers must be distinct, got {names}")
    if weights is None:
        return items, np.full(len(items), 1.0 / len(items))
    if isinstance(weights, (str, bytes)) or not isinstance(weights, (list, tuple, np.ndarray)):
        raise ValueError(f"maneuver weights must be a list of numbers, got {weights!r}")
    if len(weights) != len(items):
        raise ValueError(f"maneuver weights must be one per maneuver ({len(items)}), got {len(weights)}: "
                         f"{list(weights)!r}")
    for w in weights:
        if (isinstance(w, bool) or not isinstance(w, (int, float, np.integer, np.floating))
                or not math.isfinite(w) or w <= 0):
            raise ValueError(f"maneuver weights must be positive finite numbers, got {w!r} in "
                             f"{list(weights)!r}")
    w = np.asarray(weights, dtype=float)
    return items, w / w.sum()


def check_gap(gap: Any) -> dict[str, tuple[float, float]]:
    """``{name: (low, high)}`` of a reality-gap draw; ``ValueError`` naming what is wrong.

    ``gap``: None or a dict of :data:`GAP_RANGE_KEYWORDS` -> ``(low, high)``, finite numbers with
    ``0 <= low <= high`` (integers for ``latency_steps`` and ``latency_jitter``); both ends must be
    values the env takes (checked with :func:`vfl_env.make_config`, whose message a bad one gets)."""
    if gap is None:
        return {}
    if not isinstance(gap, dict):
        raise ValueError(f"gap must be a dict of reality-gap keyword -> (low, high), got {gap!r}")
    out = {}
    for name, bounds in gap.items():
        if name not in GAP_RANGE_KEYWORDS:
            raise ValueError(f"gap keyword {name!r} is not one the distribution draws; allowed: "
                             f"{', '.join(GAP_RANGE_KEYWORDS)}")
        integer = name in _INTEGER_GAP
        kind = "integers" if integer else "numbers"
        ok = isinstance(bounds, (list, tuple)) and len(bounds) == 2 and all(
            isinstance(b, (int, float, np.integer, np.floating)) and not isinstance(b, (bool, np.bool_))
            and math.isfinite(b) and (not integer or float(b).is_integer()) for b in bounds)
        if not ok or not 0 <= bounds[0] <= bounds[1]:
            raise ValueError(f"gap {name} must be a range (low, high) of finite {kind} with "
                             f"0 <= low <= high, got {bounds!r}")
        lo, hi = (int(b) for b in bounds) if integer else (float(b) for b in bounds)
        from vfl_env import make_config

        for end in (lo, hi):
            try:
                make_config(**{name: end})
            except (TypeError, ValueError) as exc:
                raise ValueError(f"gap {name} range {bounds!r}: {exc}") from None
        out[name] = (lo, hi)
    return out


def _gap_draw(rng: np.random.Generator, ranges: dict[str, tuple[Any, Any]]) -> tuple[tuple[str, Any], ...]:
    out = []
    for name, (lo, hi) in ranges.items():
        if name in _INTEGER_GAP:
            out.append((name, int(rng.integers(lo, hi + 1))))
        else:
            out.append((name, round(float(rng.uniform(lo, hi)), 4)))
    return tuple(out)


def sample_scenarios(n: int, seed: int = 0, maneuvers: Any = None, weights: Any = None,
                     gap: dict[str, tuple[float, float]] | None = None) -> list[Scenario]:
    """``n`` scenarios of the training distribution, a pure function of ``seed`` (and the mix:
    ``maneuvers`` and ``weights`` as :func:`check_mix` takes them; None: the random leader only; and
    ``gap``: reality-gap keywords drawn per scenario, as :func:`check_gap` takes them; None or ``{}``:
    none, the draw of today bit for bit)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    ranges = check_gap(gap)
    gap_rng = np.random.default_rng([int(seed), 0x7D15, 3]) if ranges else None
    mix = None if maneuvers is None else check_mix(maneuvers, weights)
    if mix is not None and mix[0] == [RANDOM_LEADER]:
        mix = None
    rng = np.random.default_rng([int(seed), 0x7D15])
    choice = None if mix is None else np.random.default_rng([int(seed), 0x7D15, 1])
    out = []
    for _ in range(int(n)):
        leader = _maneuver(rng)
        if choice is not None:
            picked = mix[0][int(choice.choice(len(mix[0]), p=mix[1]))]
            leader = leader if isinstance(picked, str) and picked == RANDOM_LEADER else picked
        out.append(Scenario(
            maneuver=leader, desired=sample_slot(rng), dt=float(rng.choice(TRAIN_DTS)),
            noise_std=round(float(rng.uniform(*NOISE_RANGE)), 4),
            dropout=round(float(rng.uniform(*DROPOUT_RANGE)), 4),
            gap=_gap_draw(gap_rng, ranges) if gap_rng is not None else ()))
    return out


def check_training(config: dict[str, Any]) -> None:
    """Raise ``ValueError`` if an env config meant for training or tuning touches a held-out case."""
    maneuver = config.get("maneuver", "paper")
    name = maneuver if isinstance(maneuver, str) else type(maneuver).__name__
    if isinstance(maneuver, str) and maneuver in HELD_OUT_MANEUVERS:
        raise ValueError(f"maneuver {name!r} is held out: training and tuning may not use it")
    if not isinstance(maneuver, (str, RandomManeuver)) and type(maneuver).__name__.lower() in {
            m.replace("_", "") for m in HELD_OUT_MANEUVERS}:
        raise ValueError(f"maneuver {maneuver!r} is held out: training and tuning may not use it")
    desired = config.get("desired")
    if desired is None or is_held_out_slot(desired):
        raise ValueError(f"desired slot {desired!r} is (near) a held-out slot {HELD_OUT_SLOTS}: "
                         "training and tuning may not use it (the env default is the paper's slot)")


# ------------------------------------------------------------------ the in-distribution test draws
#: ``sample_scenarios`` seed of the in-distribution test (``vfl evaluate --maneuvers train:K --slots
#: train:K``): not the validation set's (999_999) and no run's training draw (draw ``d`` of a run seeded
#: ``s`` is ``s * 1_000_000 + d``; this would be draw 888_888 of seed 0, about 2.7e6 rollouts away)
TEST_SEED = 888_888
_TEST_PREFIX = "train:"


def in_distribution_draws(k: int, seed: int = TEST_SEED) -> list[Scenario]:
    """The first ``k`` scenarios of the in-distribution test: training-distribution draws no training,
    tuning or validation run uses (their leaders and slots; ``vfl evaluate`` keeps its own ``dt``, noise
    and dropout)."""
    return sample_scenarios(k, seed=seed)


def _test_count(flag: str, text: str) -> int | None:
    if not (isinstance(text, str) and text.startswith(_TEST_PREFIX)):
        return None
    rest = text[len(_TEST_PREFIX):]
    if not rest.isdigit() or not 1 <= int(rest) <= 64:
        raise ValueError(f"{flag} {text!r}: train:K takes K in 1..64 training-distribution draws")
    return int(rest)


def expand_test_maneuvers(specs: list[Any]) -> list[Any]:
    """``train:K`` among maneuver specs -> the random leaders of the first ``K`` test draws, named
    ``train0`` ... (:func:`in_distribution_draws`); other specs as they are."""
    out: list[Any] = []
    for spec in specs:
        k = _test_count("--maneuvers", spec)
        draws = [] if k is None else in_distribution_draws(k)
        out.extend([spec] if k is None else [(f"train{i}", s.maneuver) for i, s in enumerate(draws)])
    return out


def expand_test_slots(slots: list[Any]) -> list[Any]:
    """``train:K`` among slots -> the slots of the first ``K`` test draws
    (:func:`in_distribution_draws`; training-annulus slots away from every held-out slot); other slots as
    they are."""
    out: list[Any] = []
    for slot in slots:
        k = _test_count("--slots", slot)
        out.extend([slot] if k is None else [s.desired for s in in_distribution_draws(k)])
    return out
