"""Small text helpers shared by the tables, figures and messages of several commands."""

from __future__ import annotations

__all__ = ["plural"]


def plural(n: int, word: str) -> str:
    """``plural(1, "seed")`` -> ``"1 seed"``; ``plural(5, "seed")`` -> ``"5 seeds"``.

    >>> plural(1, "seed"), plural(2, "seed")
    ('1 seed', '2 seeds')
    """
    return f"{n} {word}" if n == 1 else f"{n} {word}s"
