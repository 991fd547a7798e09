"""A hostile sweep, round two (issue 21): further inputs of the classes of docs/bad-inputs-cli.md and
docs/bad-inputs.md (outputs that are not plain files, big seeds, large sizes, unbounded lengths, user
code failing late, implausible settings, damaged checkpoints), each run as a new user would and
checked: refused with a one-line error naming the input, or the documented behaviour.

``PYTHONPATH=$PWD python tests/agents/test_hostile_sweep.py > docs/bad-inputs-sweep.md`` writes the
table from this list by running every case.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
import re
import sys
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest


@dataclass(frozen=True)
class Case:
    id: str
    kind: str  # the class of the input
    what: str  # the input, as a user would write it
    call: Callable[[Path], object]  # run in a fresh folder; returns what the documented behaviour gave
    expect: str  # "refused: REGEX" (a ValueError/SystemExit whose one-line message matches) or "ok: REGEX"


def _cli(*argv: str) -> str:
    from agents.cli import main

    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main(list(argv))
    except SystemExit as exc:
        if exc.code == 2 and err.getvalue().strip():  # argparse: its last line says what is wrong
            raise SystemExit(err.getvalue().strip().splitlines()[-1]) from None
        raise
    return (out.getvalue() + err.getvalue()).strip().splitlines()[-1] if (out.getvalue() + err.getvalue()) \
        else "exit 0"


def _paths():
    from agents.common import paths

    return paths


def _write_json_to(target: str) -> str:
    _paths().check_output_file("--json", target)
    kind, _ = _paths().output_target("--json", target)
    with contextlib.redirect_stderr(io.StringIO()):
        _paths().write_json(target, {"a": 1})
    how = {"fd": "into this process's own file descriptor", "stream": "through in place"}.get(kind, kind)
    what = "character device" if Path(target).is_char_device() else "link"
    return f"written {how}; {target} is still a {what}"


def _loop(d: Path) -> str:
    (d / "a.json").symlink_to(d / "b.json")
    (d / "b.json").symlink_to(d / "a.json")
    return _paths().check_output_file("--json", d / "a.json")


def _link_to_dir(d: Path):
    (d / "sub").mkdir()
    (d / "l.json").symlink_to(d / "sub")
    return _paths().check_output_file("--json", d / "l.json")


def _link_to_fifo(d: Path) -> str:
    import threading

    os.mkfifo(d / "p")
    (d / "l.json").symlink_to(d / "p")
    got = []
    reader = threading.Thread(target=lambda: got.append((d / "p").read_text()))
    reader.start()
    _paths().write_text(d / "l.json", "through the link\n")
    reader.join(timeout=30)
    return f"reader got {got[0]!r}; the link and the FIFO stay"


def _dangling_below_file(d: Path):
    (d / "f").write_text("x")
    (d / "l.json").symlink_to(d / "f" / "x.json")
    return _paths().check_output_file("--json", d / "l.json")


def _same_two_spellings(d: Path):
    os.chdir(d)
    return _paths().check_distinct({"--csv": "a.json", "--json": "./sub/../a.json"})


def _evaluate(*extra: str) -> str:
    return _cli("evaluate", "--policies", "fl-speed", "--maneuvers", "paper", "--seeds", "1", "--max-steps",
                "3", "--noise", "0", "--slots", "1.5,1.0", "--no-progress-bar", "--workers", "1", *extra)


def _train(d: Path, *extra: str) -> str:
    return _cli("train", "--total-timesteps", "64", "--no-progress", "--save-dir", str(d / "run"), *extra)


def _hp(d: Path, data: bytes, *extra: str) -> str:
    (d / "hp.yml").write_bytes(data)
    return _train(d, "--hyperparams", str(d / "hp.yml"), *extra)


def _train_check(**kw) -> str:
    from agents.training.args import check_args
    from agents.training.train import TrainArgs

    check_args(TrainArgs(save_dir=tempfile.mkdtemp(), overwrite=True, **kw))
    return "accepted by the checks"


def _first_obs(env, seed) -> np.ndarray:
    out = env.reset(seed=seed)[0]
    return np.concatenate([np.ravel(v) for v in out.values()]) if isinstance(out, dict) else np.ravel(out)


def _differs(make, seed, other=0) -> str:
    a, b = _first_obs(make(), seed), _first_obs(make(), other)
    return "differs from seed 0" if not np.array_equal(a, b) else "SAME AS SEED 0"


def _single(**kw):
    from vfl_env import FollowTheLeaderEnv

    return FollowTheLeaderEnv(maneuver="random", **kw)


def _vector(**kw):
    from vfl_env import FollowTheLeaderVectorEnv

    return FollowTheLeaderVectorEnv(num_envs=2, maneuver="random", **kw)


def _parallel(**kw):
    from vfl_env import formation_v1

    return formation_v1.parallel_env(n_followers=2, maneuver="random", **kw)


def _formvec(**kw):
    from vfl_env import FormationVectorEnv

    return FormationVectorEnv(num_envs=2, n_followers=2, maneuver="random", **kw)


def _aec_reset(seed) -> str:
    from vfl_env import formation_v1

    env = formation_v1.env(n_followers=2)
    env.reset(seed=seed)
    return f"reset; first agent {env.agent_selection}"


def _step(action, make=None) -> str:
    env = (make or _single)()
    env.reset(seed=0)
    reward = env.step(action)[1]
    reward = list(reward.values()) if isinstance(reward, dict) else reward
    return f"stepped, reward {float(np.mean(reward)):.3f}"


def _rollout(policy=None, maneuver="paper") -> str:
    from agents.common.rollout import Group, rollout

    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 2)), state

    rollout(policy or Zero(), [Group({"maneuver": maneuver, "max_steps": 12}, seeds=[3])], record=())
    return "ran"


class _Late:
    """A policy whose answer turns bad on its 4th call: ``how`` says how."""

    def __init__(self, how):
        self.how, self.calls = how, 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        if self.calls < 4:
            return np.zeros((len(obs), 2)), state
        return self.how(obs), state


def _late_maneuver(value):
    def maneuver(t):
        return value if t > 0.2 else (0.5, 0.0)

    maneuver.__name__ = "late_maneuver"
    return maneuver


def _resume_with(d: Path, damage: Callable[[Path], None]) -> str:
    from agents.training.checkpoints import checkpoint_files
    from agents.training.resume import checkpoint_damage

    files = checkpoint_files(d, 128)
    with zipfile.ZipFile(files["model"], "w") as zf:
        zf.writestr("data", "x" * 4000)
    files["state"].write_bytes(pickle.dumps({"s": 1}))
    damage(files)
    return f"damage found: {checkpoint_damage(d, 128)}"


def _flip_a_byte(files) -> None:
    raw = bytearray(files["model"].read_bytes())
    raw[raw.index(b"xxxx") + 10] ^= 1
    files["model"].write_bytes(bytes(raw))


def _render(d: Path, *extra: str) -> str:
    return _cli("render", "--out", str(d / "x.gif"), "--no-progress", *extra)


def _env_var(name: str, value: str, call: Callable[[], object]):
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        return call()
    finally:
        if old is None:
            del os.environ[name]
        else:
            os.environ[name] = old


def _ones(obs):
    return np.full((len(obs), 2), np.nan)


CASES = [
    # --- outputs that are not plain files
    Case("out-dev-zero", "output", "`--json /dev/zero` (a character device)",
         lambda d: _write_json_to("/dev/zero"),
         "ok: written through in place; /dev/zero is still a character"),
    Case("out-symlink-loop", "output", "`--json a.json`, a.json -> b.json -> a.json",
         _loop, "refused: --json '.*a.json' cannot be looked at \\(Too many levels of symbolic links\\)"),
    Case("out-symlink-to-folder", "output", "`--json l.json`, a symlink to a folder",
         _link_to_dir, "refused: --json '.*l.json' is a folder; give a file path"),
    Case("out-symlink-to-fifo", "output", "`--json l.json`, a symlink to a FIFO with a reader",
         _link_to_fifo, "ok: reader got 'through the link\\\\n'; the link and the FIFO stay"),
    Case("out-dangling-below-file", "output", "`--json l.json`, a dangling symlink to `FILE/x.json`",
         _dangling_below_file, "refused: --json '.*l.json': '.*f' is a file, not a folder"),
    Case("out-proc-file", "output", "`--json /proc/self/status` (an existing /proc file)",
         lambda d: _paths().check_output_file("--json", "/proc/self/status"),
         "refused: --json '/proc/self/status': (cannot write there|folder '/proc/\\d+' is not writable)"),
    Case("out-sys", "output", "`--out /sys/x` (sysfs)",
         lambda d: _paths().check_output_dir("--out", "/sys/x"),
         "refused: --out '/sys/x': cannot write there"),
    Case("out-closed-fd", "output", "`--json /dev/fd/99` (not open)",
         lambda d: _paths().check_output_file("--json", "/dev/fd/99"),
         "refused: --json '/dev/fd/99' names file descriptor 99, which is not open"),
    Case("out-stderr", "output", "`--json /dev/stderr`",
         lambda d: _write_json_to("/dev/stderr"), "ok: written into this process's own file descriptor"),
    Case("out-two-spellings", "output", "`--csv a.json --json ./sub/../a.json`",
         _same_two_spellings, "refused: --csv and --json name the same path"),
    Case("out-dev-null-twice", "output", "`vfl evaluate --csv /dev/null --json /dev/null`",
         lambda d: _evaluate("--csv", "/dev/null", "--json", "/dev/null"), "ok: \\|"),
    Case("out-evaluate-proc-csv", "output", "`vfl evaluate --summary-csv /proc/x/s.csv`",
         lambda d: _evaluate("--summary-csv", "/proc/x/s.csv"),
         "refused: vfl evaluate: --summary-csv '/proc/x/s.csv': cannot write there"),
    Case("out-bench-proc", "output", "`vfl bench --json /proc/x/b.json`",
         lambda d: _cli("bench", "--json", "/proc/x/b.json"),
         "refused: --json '/proc/x/b.json': cannot write there"),
    Case("out-train-checkpoints-folder", "output", "`vfl train --json RUN/checkpoints`",
         lambda d: _train(d, "--json", str(d / "run" / "checkpoints")),
         "refused: vfl train: --json '.*checkpoints' is one of the files the run writes"),
    Case("out-train-tb", "output", "`vfl train --json RUN/tb/x.json`",
         lambda d: _train(d, "--json", str(d / "run" / "tb" / "x.json")),
         "refused: is one of the files the run"),
    Case("out-train-resume-args", "output", "`vfl train --resume RUN --json RUN/train_args.json`",
         lambda d: _cli("train", "--resume", str(d), "--json", str(d / "train_args.json")),
         "refused: vfl train: --json '.*train_args.json' is one of the files the run writes"),
    Case("out-render-proc-json", "output", "`vfl render --out x.gif --json /proc/1/x.json`",
         lambda d: _render(d, "--json", "/proc/1/x.json"),
         "refused: --json '/proc/1/x.json': (cannot write there|folder '/proc/1' is not writable)"),
    # --- hyperparameter files and train settings
    Case("hp-missing", "train", "`--hyperparams nofile.yml`",
         lambda d: _train(d, "--hyperparams", str(d / "nofile.yml")),
         "refused: hyperparams file '.*' does not exist"),
    Case("hp-folder", "train", "`--hyperparams DIR` (a folder)",
         lambda d: _train(d, "--hyperparams", str(d)), "refused: hyperparams file '.*' does not exist"),
    Case("hp-binary", "train", "`--hyperparams` a binary file (not UTF-8)",
         lambda d: _hp(d, b"\xff\xfe\x00\x81"), "refused: hyperparams file '.*' cannot be read"),
    Case("hp-tab", "train", "`--hyperparams` with a tab in its indentation",
         lambda d: _hp(d, b"a:\n\tb: 1\n"), "refused: hyperparams file '.*' is not valid YAML at line 2"),
    Case("hp-scalar", "train", "`--hyperparams` holding one number",
         lambda d: _hp(d, b"42\n"), "refused: must be a mapping of env ids to entries .*got a int"),
    Case("train-eval-freq-negative", "train", "`vfl train --eval-freq -5`",
         lambda d: _train(d, "--eval-freq", "-5"), "refused: eval_freq must be an integer >= 0, got -5"),
    Case("train-seed-last", "train", "`TrainArgs(seed=2**32 - 1)`",
         lambda d: _train_check(seed=2**32 - 1), "ok: accepted by the checks"),
    Case("train-seed-negative", "train", "`vfl train --seed -1`",
         lambda d: _train(d, "--seed", "-1"), "refused: seed must be an integer in \\[0, 2\\*\\*32 - 1\\]"),
    # --- seeds past 64 bits
    Case("seed-single-2-200", "seed", "single `reset(seed=2**200)`",
         lambda d: _differs(_single, 2**200), "ok: differs from seed 0"),
    Case("seed-vector-list", "seed", "vector `reset(seed=[2**64, 2**64 + 1])` against `[0, 1]`",
         lambda d: _differs(_vector, [2**64, 2**64 + 1], [0, 1]), "ok: differs from seed 0"),
    Case("seed-parallel-uint64", "seed", "parallel `reset(seed=np.uint64(2**64 - 1))`",
         lambda d: "same as int" if np.array_equal(_first_obs(_parallel(), np.uint64(2**64 - 1)),
                                                   _first_obs(_parallel(), 2**64 - 1)) else "differs",
         "ok: same as int"),
    Case("seed-formvec-2-64", "seed", "`FormationVectorEnv.reset(seed=2**64)`",
         lambda d: _differs(_formvec, 2**64), "ok: differs from seed 0"),
    Case("seed-aec-10-30", "seed", "AEC `reset(seed=10**30)`", lambda d: _aec_reset(10**30),
         "ok: reset; first agent follower_0"),
    Case("seed-evaluate-negative", "seed", "`vfl evaluate --seed-offset -5`",
         lambda d: _evaluate("--seed-offset", "-5"),
         "refused: vfl evaluate: --seed-offset must be an integer >= 0"),
    Case("seed-evaluate-last", "seed", "`vfl evaluate --seed-offset 2**63 - 1 --seeds 1`",
         lambda d: _evaluate("--seed-offset", str(2**63 - 1)), "ok: \\|"),
    Case("seed-render-negative", "seed", "`vfl render --seed -1`",
         lambda d: _render(d, "--seed", "-1"),
         "refused: --seed must be an integer in \\[0, 2\\*\\*63 - 1\\]"),
    # --- sizes
    Case("size-wedge-100k", "size", "`parallel_env(n_followers=100_000, formation='wedge')`",
         lambda d: _parallel_n(100_000, "wedge"), "refused: the default slots fit at most 14 followers"),
    Case("size-formvec-200k", "size", "`FormationVectorEnv(num_envs=2, n_followers=100_000)` (chain)",
         lambda d: _formvec_n(100_000), "ok: built and reset: obs \\(2, 100000, 5\\)"),
    Case("size-cycle-100k", "size", "a 100k parent list with one cycle at its end",
         lambda d: _parallel_n(100_000, [*range(-1, 99_997), 99_999, 99_998]),
         "refused: formation parent list has a cycle through follower"),
    # --- unbounded lengths
    Case("render-steps-1e12", "length", "`vfl render --steps 1000000000000`",
         lambda d: _render(d, "--steps", "1000000000000"),
         "refused: --steps 1000000000000 is .* at most 1000000"),
    Case("render-seconds-tiny", "length", "`vfl render --seconds 1e-9` (rounds to one step)",
         lambda d: _render(d, "--seconds", "1e-9"), "ok: wrote .*x.gif \\(2 frames of 1 step"),
    Case("render-stride-zero", "length", "`vfl render --stride 0`",
         lambda d: _render(d, "--stride", "0"), "refused: .*--stride: must be > 0, got '0'"),
    Case("render-4096-frames", "length", "`vfl render --size 4096x4096 --seconds 100`",
         lambda d: _render(d, "--size", "4096x4096", "--seconds", "100"),
         "refused: keeps 1002 frames of 4096x4096"),
    Case("render-max-mb-zero", "length", "`VFL_RENDER_MAX_MB=0 vfl render`",
         lambda d: _env_var("VFL_RENDER_MAX_MB", "0", lambda: _render(d)),
         "refused: VFL_RENDER_MAX_MB must be an integer >= 1, got '0'"),
    Case("render-fps-tiny", "length", "`vfl render --fps 1e-300`",
         lambda d: _render(d, "--fps", "1e-300"), "refused: playback must be 0.01 to 1000 frames per second"),
    # --- user code failing late
    Case("policy-nan-late", "user code", "a policy that answers NaN from its 4th call",
         lambda d: _rollout(_Late(_ones)),
         "refused: step 4 \\(t = 0.15 s to 0.2 s\\) of maneuver Paper.*seed 3 "
                                           "failed: ValueError: actions must be finite"),
    Case("policy-none-late", "user code", "a policy whose predict returns None from its 4th call",
         lambda d: _rollout(_NoneAnswer()),
         "refused: policy .*_NoneAnswer failed in its predict for step 4 .*"
                                            "TypeError: cannot unpack"),
    Case("policy-strings-late", "user code", "a policy that answers strings from its 4th call",
         lambda d: _rollout(_Late(lambda obs: np.full((len(obs), 2), "go"))),
         "refused: step 4 .* failed: ValueError: actions must be real numbers .*not bools or strings"),
    Case("maneuver-none-late", "user code", "a maneuver returning None after 0.2 s",
         lambda d: _rollout(maneuver=_late_maneuver(None)),
         "refused: step \\d+ \\(t = .*\\) of maneuver FunctionManeuver\\('late_maneuver'\\)"
         ".* failed: TypeError"),
    Case("maneuver-inf-late", "user code", "a maneuver returning (inf, 0) after 0.2 s",
         lambda d: _rollout(maneuver=_late_maneuver((float("inf"), 0.0))),
         "refused: of maneuver FunctionManeuver\\('late_maneuver'\\).* failed: ValueError: maneuver callable "
         "'late_maneuver' returned a non-finite"),
    Case("maneuver-three-late", "user code", "a maneuver returning a 3-tuple after 0.2 s",
         lambda d: _rollout(maneuver=_late_maneuver((0.5, 0.0, 1.0))), "refused: failed: ValueError"),
    Case("maneuver-fast-turn", "user code", "a maneuver returning w = -1e7 rad/s after 0.2 s",
         lambda d: _rollout(maneuver=_late_maneuver((0.5, -1e7))),
         "refused: the maneuver gave the leader \\(v, w\\) = \\(0.5, -1e\\+07\\)"),
    # --- physical plausibility
    Case("dt-one", "plausibility", "`FollowTheLeaderEnv(dt=1.0)` (the bound)",
         lambda d: _step(np.zeros(2), lambda: _single(dt=1.0)), "ok: stepped"),
    Case("dt-past-one", "plausibility", "`FollowTheLeaderEnv(dt=1.0000001)`",
         lambda d: _single(dt=1.0000001), "refused: dt must be at most MAX_DT = 1 s"),
    Case("noise-bound", "plausibility", "`parallel_env(noise_std=1000)` (the bound)",
         lambda d: _step({a: np.zeros(2) for a in ("follower_0", "follower_1")},
                         lambda: _parallel(noise_std=1000)),
         "ok: stepped"),
    Case("evaluate-noise-5000", "plausibility", "`vfl evaluate --noise 5000`",
         lambda d: _cli("evaluate", "--policies", "fl-speed", "--maneuvers", "paper", "--seeds", "1",
                        "--noise", "5000", "--no-progress-bar"),
         "refused: noise_std must be at most MAX_NOISE_STD = 1000 px"),
    Case("evaluate-dt-2", "plausibility", "`vfl evaluate --dt 2`",
         lambda d: _evaluate("--dt", "2"), "refused: dt must be at most MAX_DT = 1 s"),
    Case("render-set-dt-5", "plausibility", "`vfl render --set dt=5`",
         lambda d: _render(d, "--set", "dt=5"), "refused: dt must be at most MAX_DT"),
    # --- actions
    Case("action-float16", "action", "single env action `np.float16` array",
         lambda d: _step(np.zeros(2, dtype=np.float16)), "ok: stepped"),
    Case("action-fraction", "action", "single env action `[Fraction(1, 2), 0]`",
         lambda d: _step([Fraction(1, 2), 0]), "ok: stepped"),
    Case("action-np-bool-list", "action", "single env action `[np.True_, 0.0]`",
         lambda d: _step([np.True_, 0.0]),
         "refused: action must be real numbers of shape \\(2,\\), not bools"),
    Case("action-bytes", "action", "single env action `b'\\\\x00\\\\x00'`",
         lambda d: _step(b"\x00\x00"),
         "refused: action must be real numbers of shape \\(2,\\), not bools or strings"),
    Case("action-dict", "action", "single env action `{'v': 0, 'w': 0}`",
         lambda d: _step({"v": 0, "w": 0}), "refused: action must be"),
    Case("action-vector-object-str", "action",
         "vector env actions `np.array([[0.1, 'x'], [0, 0]], dtype=object)`",
         lambda d: _step(np.array([[0.1, "x"], [0, 0]], dtype=object), _vector),
         "refused: actions must be real numbers of shape \\(2, 2\\), not bools or strings"),
    # --- damaged checkpoints
    Case("ckpt-bit-flip", "checkpoint", "a model zip with one byte of its member flipped",
         lambda d: _resume_with(d, _flip_a_byte),
         "ok: damage found: model_128_steps.zip: member 'data' fails"),
    Case("ckpt-state-empty", "checkpoint", "an empty state pickle",
         lambda d: _resume_with(d, lambda f: f["state"].write_bytes(b"")),
         "ok: damage found: model_state_128_steps.pkl: cut short \\(0 bytes"),
    Case("ckpt-none", "checkpoint", "`vfl train --resume D`, D/checkpoints empty",
         lambda d: _resume_empty(d), "refused: no checkpoint in .*checkpoints"),
]


class _NoneAnswer(_Late):
    def __init__(self):
        super().__init__(None)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return (np.zeros((len(obs), 2)), state) if self.calls < 4 else None


def _parallel_n(n, formation):
    from vfl_env import formation_v1

    formation_v1.parallel_env(n_followers=n, formation=formation)
    return "built"


def _formvec_n(n):
    from vfl_env import FormationVectorEnv

    env = FormationVectorEnv(num_envs=2, n_followers=n)
    obs, _ = env.reset(seed=0)
    return f"built and reset: obs {obs.shape}"


def _resume_empty(d: Path):
    (d / "checkpoints").mkdir()
    (d / "train_args.json").write_text(json.dumps({"args": {}, "summary": None}))
    return _cli("train", "--resume", str(d), "--no-progress")


def outcome(case: Case) -> tuple[str, str]:
    """``("refused" | "ok" | "error", one line)``: what the case gave, run in a fresh folder."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            result = case.call(Path(tmp))
            kind, message = "ok", str(result).strip().splitlines()[-1] if str(result).strip() else "ok"
        except SystemExit as exc:  # a command: its one line as it is
            kind, message = "refused", str(exc)
        except ValueError as exc:  # the API: an array in the message may span lines
            kind, message = "refused", " ".join(str(exc).split())
        except Exception as exc:  # noqa: BLE001 - the sweep records whatever comes out
            kind, message = "error", f"{type(exc).__name__}: {exc}"
        finally:
            os.chdir(cwd)
        return kind, message.replace(os.path.realpath(tmp), "D").replace(tmp, "D")


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_case(case: Case):
    kind, message = outcome(case)
    want, _, pattern = case.expect.partition(": ")
    assert kind == want, (kind, message)
    assert "\n" not in message
    assert re.search(pattern, message), (pattern, message)


def test_ids_unique_and_enough():
    assert len({c.id for c in CASES}) == len(CASES) >= 50


def test_docs_list_every_case():
    text = (Path(__file__).parents[2] / "docs" / "bad-inputs-sweep.md").read_text()
    assert f"{len(CASES)} inputs" in text
    for c in CASES:
        assert f"`{c.id}`" in text


def _markdown() -> str:
    rows = []
    for c in CASES:
        with contextlib.redirect_stderr(io.StringIO()):
            kind, message = outcome(c)
        message = message.replace("|", "\\|")
        if len(message) > 200:
            message = message[:197] + "..."
        rows.append(f"| `{c.id}` | {c.kind} | {c.what} | {kind}: {message} |")
    head = [
        "# Bad inputs: a hostile sweep, round two",
        "",
        f"{len(CASES)} inputs beyond the catalogued ones ([bad-inputs.md](bad-inputs.md),",
        "[bad-inputs-cli.md](bad-inputs-cli.md)), of the classes of issue 21: outputs that are not plain",
        "files, seeds past 64 bits, large sizes, unbounded lengths, user code failing late, implausible",
        "settings, actions that are not numbers, damaged checkpoints.  Each was run as a new user would;",
        "`refused` is a one-line error naming the input, `ok` the documented behaviour.  Every row is a",
        "case of `tests/agents/test_hostile_sweep.py::test_case[<id>]`, which checks the outcome and its",
        "message.",
        "",
        "Generated by `PYTHONPATH=$PWD python tests/agents/test_hostile_sweep.py > docs/bad-inputs-sweep.md`",
        "(the result column is what each input gives when run).",
        "",
        "| id | class | input | result |",
        "|---|---|---|---|",
    ]
    return "\n".join(head + rows) + "\n"


if __name__ == "__main__":
    import warnings

    warnings.simplefilter("ignore")
    sys.stdout.write(_markdown())
