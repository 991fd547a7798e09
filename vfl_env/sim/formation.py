"""Formation graphs: who follows whom, and where.

A formation is a parent list over followers ``0..N-1``: ``parents[i]`` is the index of the robot
follower ``i`` watches, ``-1`` for the leader.  It must be a tree rooted at the leader (no cycles).

- ``"chain"``: ``parents = (-1, 0, 1, ..., N-2)``, each follows the robot ahead (a string).
- ``"wedge"``: ``parents = (-1, ..., -1)``, all follow the leader at their own slots.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

__all__ = ["resolve_parents", "topological_order", "children", "default_slots", "subtree"]

DEFAULT_SLOT = (1.5, 1.0)


def resolve_parents(formation: str | Sequence[int], n_followers: int) -> tuple[int, ...]:
    """Parent list of ``formation`` for ``n_followers``; raises ``ValueError`` for a bad graph."""
    if isinstance(n_followers, bool) or not isinstance(n_followers, (int, np.integer)):
        raise ValueError(f"n_followers must be an integer >= 1, got {n_followers!r}")
    if n_followers < 1:
        raise ValueError(f"n_followers must be >= 1, got {n_followers!r}")
    n = int(n_followers)
    if isinstance(formation, str):
        if formation == "chain":
            return tuple(range(-1, n - 1))
        if formation == "wedge":
            return (-1,) * n
        raise ValueError(
            f"formation must be 'chain', 'wedge' or a parent list, got {formation!r}"
        )
    try:
        entries = list(formation)
    except TypeError as exc:
        raise ValueError(f"formation must be 'chain', 'wedge' or a parent list, got {formation!r}") from exc
    if not all(isinstance(p, (int, np.integer)) and not isinstance(p, bool) for p in entries):
        raise ValueError(f"formation parent list must hold integers (-1 = the leader), got {_shown(entries)}")
    parents = tuple(int(p) for p in entries)
    if len(parents) != n:
        raise ValueError(
            f"formation parent list has {len(parents)} entries but n_followers={n}: {_shown(entries)}"
        )
    for i, p in enumerate(parents):
        if not -1 <= p < n or p == i:
            raise ValueError(
                f"formation[{i}] = {p} must be -1 (the leader) or another follower in 0..{n - 1}"
            )
    state = [0] * n  # 0 unvisited, 1 on the current walk, 2 known to reach the leader: linear in n
    for i in range(n):
        node, walk = i, []
        while node != -1 and state[node] == 0:
            state[node] = 1
            walk.append(node)
            node = parents[node]
        if node != -1 and state[node] == 1:
            raise ValueError(f"formation parent list has a cycle through follower {node}: {_shown(entries)}")
        for w in walk:
            state[w] = 2
    return parents


def _shown(entries: list) -> str:
    """A parent list as an error shows it: whole up to 20 entries, else its ends (a 100k list's repr
    would be a 600 kB message)."""
    if len(entries) <= 20:
        return repr(entries)
    head, tail = ", ".join(map(repr, entries[:8])), ", ".join(map(repr, entries[-4:]))
    return f"[{head}, ..., {tail}] ({len(entries)} entries)"


def topological_order(parents: Sequence[int]) -> tuple[int, ...]:
    """Followers ordered so that every parent comes before its children (breadth first)."""
    kids = children(parents)
    order: list[int] = []
    frontier = [-1]
    while frontier:
        frontier = [i for p in frontier for i in kids.get(p, ())]
        order.extend(frontier)
    return tuple(order)


def children(parents: Sequence[int]) -> dict[int, list[int]]:
    """The children of every robot (``-1`` the leader), each list in follower order."""
    kids: dict[int, list[int]] = {}
    for i, p in enumerate(parents):
        kids.setdefault(p, []).append(i)
    return kids


def subtree(parents: Sequence[int], root: int) -> set[int]:
    """``root`` and all followers below it."""
    kids = children(parents)
    out, stack = {root}, [root]
    while stack:
        for i in kids.get(stack.pop(), ()):
            out.add(i)
            stack.append(i)
    return out


#: the default slots' outermost separation, as a fraction of r_max (room to correct before losing sight)
FIT = 0.9


def default_slots(parents: Sequence[int], base: Sequence[float] = DEFAULT_SLOT,
                  r_min: float | None = None, r_max: float | None = None) -> np.ndarray:
    """Default desired image-plane slots ``(N, 2)``.

    The k-th child of a parent (k = 0, 1, 2, ...) sits at ``base * s * (k // 2 + 1)``, mirrored to
    the other side (``x2 -> -x2``) for odd k: an echelon for a chain, a V for a wedge.  ``s = 1``
    unless the parent's outermost child would then lie at or beyond ``r_max``: then ``s`` shrinks
    that parent's arms so that it lies at ``FIT * r_max`` (so a wedge of any N fits).  With
    ``r_min`` too, a parent with so many children that its innermost slot falls inside ``r_min``
    raises ``ValueError`` saying how many fit.

    >>> default_slots((-1, -1, -1, -1, -1), r_max=4.0)[-1].round(3)  # 5 behind the leader: compressed
    array([2.995, 1.997])
    """
    parents = tuple(parents)
    length = float(np.hypot(*base))
    counts = Counter(parents)  # children per parent, in one pass (parents.count(p) per p was O(N^2))
    per = {p: (c + 1) // 2 for p, c in counts.items()}  # arm length (ranks) of each parent
    scale = dict.fromkeys(per, 1.0)
    if r_max is not None:
        for p, ranks in per.items():
            if length * ranks >= r_max:  # the plain echelon / V would not fit: shrink it to FIT r_max
                scale[p] = FIT * r_max / (length * ranks)
            if r_min is not None and length * scale[p] <= r_min:
                most = 2 * max(1, int(np.ceil(FIT * r_max / r_min)) - 1)
                raise ValueError(
                    f"n_followers={len(parents)}: the default slots fit at most {most} followers behind "
                    f"one robot with r_min={r_min}, r_max={r_max} ({counts[p]} follow "
                    f"{'the leader' if p < 0 else f'follower {p}'}); pass desired=[(x1*, x2*), ...] "
                    "(one slot per follower), or widen r_min..r_max")
    slots = np.zeros((len(parents), 2))
    count: dict[int, int] = {}
    for i, p in enumerate(parents):
        k = count.get(p, 0)
        count[p] = k + 1
        rank = (k // 2 + 1) * scale[p]
        slots[i] = (base[0] * rank, base[1] * rank * (1 if k % 2 == 0 else -1))
    return slots
