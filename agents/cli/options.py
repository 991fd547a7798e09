"""Flag conventions shared by every ``vfl`` command.

``--set KEY=VALUE`` (repeatable) is the one way to pass keywords a command has no flag for: env
config keywords in ``render`` and ``tune``, algorithm keywords in ``train``.  VALUE is read as a
Python/JSON literal when it is one (``2``, ``0.5``, ``true``, ``null``, ``[1, 2]``, ``'paper'``) and
kept as a string otherwise; ``train`` also takes one JSON object (``--set '{"gamma": 0.9}'``),
the form it took before.

>>> parse_settings(["noise_std=2", "dropout=0.2", "maneuver=weave", "flag=true"], flag="--set")
{'noise_std': 2, 'dropout': 0.2, 'maneuver': 'weave', 'flag': True}
>>> parse_settings(['{"learning_rate": 0.001}', "gamma=0.9"], flag="--set")
{'learning_rate': 0.001, 'gamma': 0.9}
"""

from __future__ import annotations

import ast
import json
from collections.abc import Iterable
from typing import Any

__all__ = ["SET_HELP", "parse_value", "parse_settings", "policy_help"]

#: the help text of every command's ``--set``
SET_HELP = "KEY=VALUE, repeatable; VALUE is read as a number, true/false/null, a list or a string"

_WORDS = {"true": True, "false": False, "null": None, "none": None}


def parse_value(text: str) -> Any:
    """A literal (number, bool, None, list, dict, quoted string) from ``text``, else ``text`` itself."""
    word = text.strip()
    if word.lower() in _WORDS:
        return _WORDS[word.lower()]
    try:
        return ast.literal_eval(word)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        pass
    try:
        return json.loads(word)
    except (ValueError, RecursionError):
        return text


def parse_settings(items: Iterable[str] | None, *, flag: str = "--set") -> dict[str, Any]:
    """``{KEY: VALUE}`` from ``KEY=VALUE`` items (or JSON objects); ``ValueError`` names the bad item.

    A key given twice is an error (the second would silently win otherwise).
    """
    out: dict[str, Any] = {}

    def put(key: str, value: Any, item: str) -> None:
        if key in out:
            raise ValueError(f"{flag} gives {key!r} twice ({item!r}); give each key once")
        out[key] = value

    for item in items or ():
        if not isinstance(item, str):
            raise ValueError(f"{flag} takes KEY=VALUE strings, got {item!r}")
        text = item.strip()
        if text.startswith("{"):
            try:
                obj = json.loads(text)
            except ValueError as exc:
                raise ValueError(f"{flag} {item!r} starts with '{{' but is not a JSON object ({exc}); "
                                 "use KEY=VALUE or a JSON object such as '{\"gamma\": 0.9}'") from exc
            if not isinstance(obj, dict):
                raise ValueError(f"{flag} takes KEY=VALUE or a JSON object, got {item!r}")
            for key, value in obj.items():
                put(str(key), value, item)
            continue
        key, sep, value = text.partition("=")
        key = key.strip()
        if not sep or not key or not key.replace("_", "a").replace(".", "a").isalnum():
            raise ValueError(f"{flag} takes KEY=VALUE (KEY a keyword name), got {item!r}")
        put(key, parse_value(value), item)
    return out


def policy_help() -> str:
    """The policy specs every command that takes a policy accepts, for its ``--help``."""
    from agents.policies.registry import _PREFIXES, POLICY_SPECS

    names = ", ".join(POLICY_SPECS)
    prefixes = ", ".join(f"{p}:PATH" for p in _PREFIXES)
    return (f"a built-in policy ({names}), {prefixes}, module:factory or path/to/file.py:factory "
            "(factory(env) returns an object with predict), each optionally as NAME=SPEC")
