"""Rollouts over processes: :func:`run_jobs` runs several :func:`agents.common.rollout.rollout` jobs
on every core, results bit-identical to one process and in job order.

A :class:`Job` is a policy factory ``env -> policy`` and its groups; the policy is built inside the
worker.  With the ``"fork"`` context (the default where it exists) the workers inherit the jobs, so
any factory works, a user's policy loaded from a file included; with ``"spawn"`` or
``"forkserver"`` the jobs are pickled (module-level factories, ``functools.partial`` of them, spec
strings bound with ``functools.partial(agents.policies.make_policy, spec)``).

torch's intra-op thread count changes the last bits of a matmul, and a forked child must not run
torch on several threads once its parent did (OpenMP is not fork-safe: it hangs), so every job, in
a worker or in this process, runs torch on ``torch_threads`` threads (default 1).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.common.rollout import Episodes, Group, rollout

__all__ = ["Job", "run_jobs", "default_workers"]


@dataclass(frozen=True)
class Job:
    """One :func:`rollout` for :func:`run_jobs`: ``policy`` (a factory ``env -> policy``, built in the
    worker; picklable for the ``"spawn"`` context), its groups, and :func:`rollout`'s keywords
    (``record``, ``steps``, ``autoreset``, ``share``, ``batch``, ``deterministic``; a ``callback``
    only where the jobs run in this process, ``workers=1``)."""

    policy: Any
    groups: Sequence[Group]
    options: Mapping[str, Any] = field(default_factory=dict)


def default_workers() -> int:
    """The cores this process may run on (``os.sched_getaffinity``, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class _TorchThreads:
    """torch's intra-op threads set to ``n`` for a job (and restored after it, in this process)."""

    def __init__(self, n: int):
        self.n, self.old = n, None

    def apply(self) -> None:
        torch = sys.modules.get("torch")
        if torch is not None and torch.get_num_threads() != self.n:
            if self.old is None:
                self.old = torch.get_num_threads()
            torch.set_num_threads(self.n)

    def restore(self) -> None:
        if self.old is not None:
            sys.modules["torch"].set_num_threads(self.old)
            self.old = None


class _AfterBuild:
    """A factory whose policy is built before torch's threads are set (building may import torch)."""

    def __init__(self, factory: Callable, threads: _TorchThreads):
        self.factory, self.threads = factory, threads

    def __call__(self, env: Any) -> Any:
        made = self.factory(env)
        self.threads.apply()
        return made


def _run_job(job: Job, torch_threads: int) -> list[Episodes]:
    threads = _TorchThreads(torch_threads)
    wrapped: dict[int, Any] = {}

    def wrap(p: Any) -> Any:
        if p is None or _has_predict(p) or not callable(p):
            return p
        return wrapped.setdefault(id(p), _AfterBuild(p, threads))

    groups = [dataclasses.replace(g, policy=[wrap(p) for p in g.policy]
                                  if isinstance(g.policy, Sequence) and not isinstance(g.policy, (str, bytes))
                                  else wrap(g.policy)) for g in job.groups]
    threads.apply()
    try:
        return rollout(wrap(job.policy), groups, **job.options)
    finally:
        threads.restore()


_FORKED_JOBS: list[Job] | None = None  # the jobs a forked worker inherits (no pickling of policies)


def _run_forked(index: int, torch_threads: int) -> list[Episodes]:
    return _run_job(_FORKED_JOBS[index], torch_threads)


def _init_worker(torch_threads: int) -> None:
    _TorchThreads(torch_threads).apply()  # before anything in this process can run torch


def run_jobs(jobs: Sequence[Job], *, workers: int | None = None, context: str | None = None,
             torch_threads: int = 1,
             on_result: Callable[[int, list[Episodes]], None] | None = None) -> list[list[Episodes]]:
    """Each job's :func:`rollout` results, in job order, over ``workers`` processes (default
    :func:`default_workers`; 1: in this process).  ``context``: ``"fork"`` (default where available:
    workers inherit the jobs, so any factory works, user code loaded from files included) or
    ``"spawn"``/``"forkserver"`` (jobs are pickled: module-level factories or
    ``functools.partial`` of them).  Every job runs torch on ``torch_threads`` threads, so results
    do not depend on ``workers``.  ``on_result(index, result)`` is called in this process as each
    job finishes (in completion order)."""
    global _FORKED_JOBS
    jobs = list(jobs)
    for i, job in enumerate(jobs):
        if not isinstance(job, Job):
            raise ValueError(f"jobs[{i}] must be a Job, got {type(job).__name__} {job!r}")
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1 (or None: every core), got {workers!r}")
    for i, job in enumerate(jobs):
        if "callback" in job.options and min(int(workers), len(jobs)) > 1:
            raise ValueError(f"jobs[{i}].options: a callback cannot cross processes (workers = {workers}); "
                             "use on_result, or workers=1")
    if isinstance(torch_threads, bool) or not isinstance(torch_threads, (int, np.integer)) \
            or torch_threads < 1:
        raise ValueError(f"torch_threads must be an integer >= 1, got {torch_threads!r}")
    methods = multiprocessing.get_all_start_methods()
    context = context or ("fork" if "fork" in methods else "spawn")
    if context not in methods:
        raise ValueError(f"context must be one of {methods}, got {context!r}")
    workers = min(int(workers), len(jobs))
    results: list[Any] = [None] * len(jobs)
    if workers <= 1:
        for i, job in enumerate(jobs):
            results[i] = _run_job(job, torch_threads)
            if on_result is not None:
                on_result(i, results[i])
        return results
    from concurrent.futures import ProcessPoolExecutor, as_completed

    forked = context == "fork"
    if forked:
        _FORKED_JOBS = jobs
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(context),
                                 initializer=_init_worker, initargs=(torch_threads,)) as pool:
            futures = {(pool.submit(_run_forked, i, torch_threads) if forked
                        else pool.submit(_run_job, job, torch_threads)): i for i, job in enumerate(jobs)}
            for future in as_completed(futures):
                i = futures[future]
                results[i] = future.result()
                if on_result is not None:
                    on_result(i, results[i])
    finally:
        _FORKED_JOBS = None
    return results


def _has_predict(obj: Any) -> bool:
    return callable(getattr(obj, "predict", None)) and not isinstance(obj, type)
