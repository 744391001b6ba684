"""Many independent runs spread over the machine's cores in separate processes, with a progress bar.

Each worker process builds its own problem (OMPL objects do not pickle; numba kernels load from the cache),
then runs jobs; results come back as plain dicts and numpy arrays.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
from typing import Callable, Iterable


class Progress:
    """A progress bar on stderr (tqdm), with the last run's result as a note after it."""

    def __init__(self, total: int, label: str, stream=sys.stderr):
        from tqdm import tqdm
        self._bar = tqdm(total=total, desc=label, file=stream, dynamic_ncols=True, smoothing=0.0,
                         bar_format="{desc} [{bar}] {n_fmt}/{total_fmt} {elapsed}<{remaining} {postfix}")

    @property
    def done(self) -> int:
        return self._bar.n

    def advance(self, note: str = "") -> None:
        if note:
            self._bar.set_postfix_str(note, refresh=False)
        self._bar.update(1)
        if self._bar.n == self._bar.total:
            self._bar.close()


def workers(n_jobs: int) -> int:
    return max(1, min(n_jobs, os.cpu_count() or 1))


def run_parallel(jobs: list, init: Callable, init_args: tuple, work: Callable, label: str,
                 note: Callable[[dict], str] | None = None, processes: int | None = None) -> list[dict]:
    """Results of work(job) for every job (in job order). `init(*init_args)` runs once per worker process;
    both must be importable module-level functions."""
    processes = processes or workers(len(jobs))
    progress = Progress(len(jobs), label)
    results: list[dict | None] = [None] * len(jobs)
    if processes == 1:
        init(*init_args)
        for i, job in enumerate(jobs):
            results[i] = work(job)
            progress.advance(note(results[i]) if note else "")
        return results
    context = multiprocessing.get_context("spawn")
    with context.Pool(processes, initializer=init, initargs=init_args) as pool:
        for i, result in pool.imap_unordered(_indexed, [(work, i, job) for i, job in enumerate(jobs)]):
            results[i] = result
            progress.advance(note(result) if note else "")
    return results


def _indexed(packed):
    work, i, job = packed
    return i, work(job)


def summarize(values: Iterable[float]) -> dict:
    import numpy as np
    array = np.asarray(list(values), dtype=float)
    if array.size == 0:
        return {"mean": None, "std": None, "median": None, "min": None, "p90": None, "max": None, "n": 0}
    return {"mean": float(array.mean()), "std": float(array.std(ddof=1)) if array.size > 1 else 0.0,
            "median": float(np.median(array)), "min": float(array.min()), "p90": float(np.percentile(array, 90)),
            "max": float(array.max()), "n": int(array.size)}
