"""Which optional extra a command needs, said in one line instead of a traceback.

``pip install vfl-env`` holds the envs, the scripted baselines and the commands that only run them;
a learned follower, training, GIF/MP4 rendering and the training-seed statistics need an extra
(``pip install "vfl-env[train]"``).  :data:`EXTRAS` maps the missing module to its extra;
:func:`require` checks before a command starts, :func:`message` turns a ``ModuleNotFoundError``
raised later into the line :func:`agents.cli.vfl.main` prints.

>>> message("train", ModuleNotFoundError("No module named 'torch'", name="torch"))
'vfl train: needs torch, which is not installed: pip install "vfl-env[train]"'
>>> message("evaluate", ModuleNotFoundError("No module named 'numpy_extra'", name="numpy_extra")) is None
True
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable

__all__ = ["EXTRAS", "extra_of", "install_hint", "message", "require", "require_for_policies"]

#: top-level module -> the extra of pyproject.toml that installs it
EXTRAS: dict[str, str] = {
    "stable_baselines3": "train",
    "torch": "train",
    "yaml": "train",
    "tensorboard": "train",
    "rich": "train",
    "imageio": "render",
    "optuna": "search",
    "rliable": "stats",
    "arch": "stats",
    "pandas": "stats",
    "ray": "rllib",
    "mpe2": "bench",
    "vmas": "bench",
}

def extra_of(module: str | None) -> str | None:
    """The extra that installs ``module`` (a dotted name; its top-level package counts), or None."""
    return EXTRAS.get((module or "").partition(".")[0])


def install_hint(extra: str) -> str:
    """``pip install "vfl-env[EXTRA]"`` (Ray RLlib pins gymnasium 1.2.2: a venv of its own)."""
    hint = f'pip install "vfl-env[{extra}]"'
    if extra == "rllib":
        hint += " in a venv of its own (ray[rllib] pins gymnasium==1.2.2)"
    return hint


def message(command: str, exc: ModuleNotFoundError) -> str | None:
    """The one line for ``exc`` in ``vfl COMMAND``, or None when its module belongs to no extra (then
    it is a bug, and its traceback is the useful report)."""
    extra = extra_of(exc.name)
    if extra is None:
        return None
    return f"vfl {command}: needs {exc.name.partition('.')[0]}, which is not installed: {install_hint(extra)}"


def _missing(modules: Iterable[str]) -> list[str]:
    out = []
    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):  # a parent package missing, or a module set to None
            found = False
        if not found:
            out.append(module)
    return out


def require(command: str, *modules: str, what: str = "", alternative: str = "") -> None:
    """``SystemExit`` with the one-line install hint unless every module in ``modules`` imports;
    ``what`` is the subject of the line (default: this command), ``alternative`` another way out."""
    missing = _missing(modules)
    if not missing:
        return
    extras = list(dict.fromkeys(extra_of(m) or "train" for m in missing))
    hint = " and ".join(install_hint(e) for e in extras)
    tops = [m.partition(".")[0] for m in missing]
    names = tops[0] if len(tops) == 1 else ", ".join(tops[:-1]) + " and " + tops[-1]
    subject = f"{what} needs" if what else "needs"
    raise SystemExit(f"vfl {command}: {subject} {names}, not installed: {hint}"
                     + (f" ({alternative})" if alternative else ""))


def _readable_without_sb3(spec: str) -> bool:
    """Whether the model of a ``pretrained*`` or ``sb3:PATH`` spec is read in full from its files
    (:mod:`agents.policies.saved`: an MlpPolicy actor and its normaliser, no SB3 or torch needed)."""
    from pathlib import Path

    from agents.policies.saved import Unrecognised, read_normalizer, read_saved
    from agents.policies.sb3 import _find_files  # the loader's own file rules (it imports no SB3)
    from agents.policies.shipped import shipped_dir

    try:
        model, norm = _find_files(shipped_dir(spec) or Path(spec[4:]).expanduser())
        read_saved(model)
        if norm is not None:
            read_normalizer(norm)
    except (Unrecognised, OSError, ValueError):
        return False
    return True


def require_for_policies(command: str, specs: Iterable) -> None:
    """Before any episode: the extras the policy specs need (``rllib:PATH``: Ray RLlib; ``pretrained*``
    and ``sb3:PATH``: the train extra, unless the model is read in full without it, as the shipped
    followers are); the scripted baselines and user files need none.  ``specs``: ``--policies``
    entries, or ``(label, spec)`` pairs of the members of sets of runs."""
    from agents.common.shipped import shipped_dir
    from agents.policies.specs import parse_spec

    learned = []
    for item in specs:
        if isinstance(item, tuple) and len(item) == 2:
            text, spec = item[0], item[1]
        elif isinstance(item, str):
            text, spec = item, parse_spec(item).spec
        else:
            continue
        if shipped_dir(spec) is not None or spec.startswith("sb3:"):
            learned.append((text, spec))
    if learned and _missing(("stable_baselines3", "torch")):
        unread = [text for text, spec in learned if not _readable_without_sb3(spec)]
        if unread:
            require(command, "stable_baselines3", "torch", what=f"--policies {' '.join(unread)}",
                    alternative="or leave those learned followers out of --policies")
