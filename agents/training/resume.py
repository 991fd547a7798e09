"""A ``vfl train`` run folder: what a run writes there, how ``overwrite`` clears it, and how
``resume=DIR`` finds the newest checkpoint and checks that nothing else changed.

``train_args.json`` is written before the first step (``summary: null`` until the end), so an
interrupted run can be resumed: :func:`resumed` rebuilds its :class:`~agents.training.args.TrainArgs`
from that file (refusing, through :func:`check_resume`, any given setting that differs, except
:data:`RESUME_MAY_CHANGE`), finds the newest checkpoint, and :func:`restore_callbacks` puts the
callbacks' counters, the eval env and the RNG states back (:mod:`agents.training.checkpoints`).
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.common.jsonable import jsonable
from agents.training.args import TrainArgs

__all__ = ["RUN_FILES", "RESUME_MAY_CHANGE", "Checkpoint", "remove_previous_run", "check_resume", "resumed",
           "restore_callbacks", "run_file", "checkpoint_damage"]

#: What a run writes in its ``save_dir``, as ``(folder, file name pattern)`` (``""``: the folder
#: itself): the files ``overwrite`` removes (with the atomic writes' temporary files) before training.
RUN_FILES: tuple[tuple[str, str], ...] = (
    ("", r"model\.zip|vecnormalize\.pkl|train_args\.json|held_out\.json|validation(_episodes)?\.csv"),
    ("best", r"model\.zip|vecnormalize\.pkl|best\.json"),
    ("checkpoints", r"model_(state_|replay_buffer_|vecnormalize_)?\d+_steps\.(zip|pkl)"),
    ("eval", r"evaluations\.npz"),
    ("logs", r"progress(_from_\d+)?\.csv"),
    ("tb", r"events\.out\.tfevents\..*"),
)

#: the settings a resumed run may take from its own command line (they change what is shown while it
#: runs, not what it writes); every other one comes from the run's train_args.json
RESUME_MAY_CHANGE = ("progress_bar", "verbose")
#: how the refusals name a setting (its ``vfl train`` flag)
_FLAGS = {"overrides": "--set", "progress_bar": "--no-progress-bar"}


@dataclass(frozen=True)
class Checkpoint:
    """The newest checkpoint of a run: the model zip and the VecNormalize statistics (None: none)."""

    model: Path
    vecnormalize: Path | None


def run_file(save: str | Path, path: str | Path) -> bool:
    """Whether ``path`` (symlinks followed) is, or may become, one of the files a run writes in its
    ``save`` folder (:data:`RUN_FILES`, or anything in its sub-folders): an output that would replace
    (or be replaced by) the run's own model, normaliser, checkpoints or logs."""
    import os

    root = Path(os.path.realpath(os.path.expanduser(str(save))))
    target = Path(os.path.realpath(os.path.expanduser(str(path))))
    try:
        rel = target.relative_to(root)
    except ValueError:
        return False
    folder = str(rel.parent) if str(rel.parent) != "." else ""
    for sub, pattern in RUN_FILES:
        if sub and (folder == sub or folder.startswith(sub + os.sep) or str(rel) == sub):
            return True
        if folder == sub and re.fullmatch(pattern, rel.name):
            return True
    return False


def remove_previous_run(save: Path) -> list[Path]:
    """Remove the files of :data:`RUN_FILES` in ``save`` (and the folders of them left empty); returns
    what was removed.  Anything else in ``save`` stays."""
    removed = []
    for sub, pattern in RUN_FILES:
        folder = save / sub if sub else save
        if not folder.is_dir():
            continue
        temp = rf"\.(?:{pattern})\.\w+\.\w+"  # agents.common.paths.atomic_path's .NAME.XXXXXXXX.SUFFIX
        for path in sorted(folder.iterdir()):
            if (re.fullmatch(pattern, path.name) or re.fullmatch(temp, path.name)) and not path.is_dir():
                path.unlink()
                removed.append(path)
        if sub and not any(folder.iterdir()):
            folder.rmdir()
            removed.append(folder)
    return removed


def _flag(name: str) -> str:
    return _FLAGS.get(name, "--" + name.replace("_", "-"))


def _shown(value: Any) -> str:
    if value is None:
        return "default (unset)"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (list, tuple)):
        return " ".join(str(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value)
    return str(value)


def _differs(name: str, value: Any, stored: Any, run: Path) -> str | None:
    """Why the given ``value`` of setting ``name`` may not resume the run stored with ``stored``."""
    if name == "save_dir":
        if Path(value).resolve() != run.resolve():
            return (f"--save-dir {value} differs from --resume {run} (a resumed run writes into its own "
                    "folder)")
    elif name == "overwrite":
        if value:
            return "--overwrite would remove the run being resumed"
    elif json.dumps(jsonable(value)) != json.dumps(jsonable(stored)):
        shown = "" if isinstance(value, bool) else f" {_shown(value)}"
        return f"{_flag(name)}{shown} differs from its {_shown(stored)}"
    return None


def check_resume(resume: str | Path, given: dict[str, Any]) -> dict[str, Any]:
    """The stored settings (``TrainArgs`` fields) of the run in folder ``resume``; ``ValueError`` if it
    has no train_args.json, or naming every setting of ``given`` (field: value, as set on the command
    line or in code) other than :data:`RESUME_MAY_CHANGE` that differs from the stored one."""
    run = Path(resume)
    path = run / "train_args.json"
    if not path.is_file():
        raise ValueError(f"--resume {str(run)!r}: no train_args.json there (not a vfl train run folder)")
    fields = {f.name for f in dataclasses.fields(TrainArgs)}
    stored = {k: v for k, v in json.loads(path.read_text())["args"].items() if k in fields}
    differ = [why for name, value in given.items()
              if name not in RESUME_MAY_CHANGE and name != "resume" and name in fields
              and (why := _differs(name, value, stored.get(name), run)) is not None]
    if differ:
        raise ValueError(f"--resume takes every setting from {str(path)!r}; {'; '.join(differ)} "
                         f"(drop the flag{'s' if len(differ) > 1 else ''})")
    return stored


def resumed(args: TrainArgs) -> tuple[TrainArgs, Checkpoint]:
    """The stored settings of the run in ``args.resume`` and its newest checkpoint; ``ValueError``
    saying what is missing, or naming a setting of ``args`` other than its default that differs from
    the stored one.  A checkpoint's zip is written last (:mod:`agents.training.checkpoints`), so the
    newest one is complete unless something cut a file afterwards: a damaged one
    (:func:`checkpoint_damage`) is skipped for the newest intact one, saying so on stderr."""
    from agents.training.checkpoints import checkpoint_files

    run = Path(args.resume)
    default = TrainArgs()
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainArgs)
             if jsonable(getattr(args, f.name)) != jsonable(getattr(default, f.name))}
    values = check_resume(run, given)
    values.update(save_dir=str(run), resume=str(run), progress_bar=args.progress_bar, verbose=args.verbose)
    steps = sorted((int(m.group(1)), p) for p in (run / "checkpoints").glob("model_*_steps.zip")
                   if (m := re.fullmatch(r"model_(\d+)_steps\.zip", p.name)))
    if not steps:
        raise ValueError(f"--resume {str(run)!r}: no checkpoint in {str(run / 'checkpoints')!r} (train "
                         "with --checkpoint-freq N > 0 to be able to resume)")
    damaged, chosen = [], None
    for n, path in reversed(steps):  # the newest intact one (a copy or a full disk may cut a file)
        why = checkpoint_damage(run / "checkpoints", n)
        if why is None:
            chosen = n, path
            break
        damaged.append(f"{n} steps ({why})")
    if chosen is None:
        raise ValueError(f"--resume {str(run)!r}: every checkpoint in {str(run / 'checkpoints')!r} is "
                         f"damaged: {'; '.join(damaged)}")
    n, model = chosen
    if damaged:
        import sys

        print(f"vfl train: --resume {str(run)!r}: skipped the damaged checkpoint"
              f"{'s' if len(damaged) > 1 else ''} at {'; '.join(damaged)}; resuming from the newest intact "
              f"one, at {n} steps ({model.name})", file=sys.stderr)
    norm = checkpoint_files(run / "checkpoints", n)["vecnormalize"]
    return TrainArgs(**values), Checkpoint(model, norm if norm.is_file() else None)


def checkpoint_damage(folder: Path, n: int) -> str | None:
    """Why the checkpoint at ``n`` steps in ``folder`` cannot be resumed from (None: it is intact): its
    model zip must pass zip's CRC check and each of its pickles that exists must be whole (a pickle
    ends with its STOP opcode, ``.``), read without loading them."""
    import zipfile

    from agents.training.checkpoints import checkpoint_files

    files = checkpoint_files(folder, n)
    try:
        with zipfile.ZipFile(files["model"]) as zf:
            bad = zf.testzip()
        if bad is not None:
            return f"{files['model'].name}: member {bad!r} fails its CRC check"
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        return f"{files['model'].name}: not a complete zip ({exc})"
    for key in ("state", "replay_buffer", "vecnormalize"):
        path = files[key]
        if not path.exists():
            continue
        try:
            with open(path, "rb") as fh:
                size = fh.seek(0, 2)
                if size:
                    fh.seek(-1, 2)
                whole = size > 0 and fh.read(1) == b"."
        except OSError as exc:
            return f"{path.name}: cannot be read ({exc.strerror})"
        if not whole:
            return f"{path.name}: cut short ({size} bytes, no pickle end)"
    return None


def _restore_evaluations(callback, path: Path, done: int, n_slots: int) -> None:
    """An EvalCallback of a resumed run goes on from the checkpoint: its call counter and the
    evaluations it had logged up to ``done`` steps (``path``: its evaluations.npz)."""
    callback.n_calls = done // n_slots
    if not path.is_file():
        return
    with np.load(path) as logged:
        keep = logged["timesteps"] <= done
        callback.evaluations_timesteps = [int(t) for t in logged["timesteps"][keep]]
        callback.evaluations_results = [list(r) for r in logged["results"][keep]]
        callback.evaluations_length = [list(r) for r in logged["ep_lengths"][keep]]


def restore_callbacks(model, state: dict[str, Any], checkpoint: Checkpoint, callbacks, save: Path,
                      n_slots: int) -> None:
    """Put a resumed run back where its checkpoint left it: the scenario re-draw counter, the eval
    callback (``n_slots``: the training VecEnv's envs) and its env, then the model's RNG and env
    states.  Call it last before ``learn``: nothing may draw from the restored generators in between.
    ``callbacks``: :class:`agents.training.build.Callbacks`."""
    from agents.training.checkpoints import restore, set_env_state

    if callbacks.redraw is not None:
        callbacks.redraw.rollouts = state["redraw_rollouts"]
    if getattr(callbacks, "validation", None) is not None:
        callbacks.validation.restore(int(model.num_timesteps))
    if callbacks.evaluation is not None:
        _restore_evaluations(callbacks.evaluation, save / "eval" / "evaluations.npz",
                             int(model.num_timesteps), n_slots)
        if state.get("eval_env") is not None:
            set_env_state(callbacks.eval_env, state["eval_env"])
    restore(model, state, checkpoint.model)
