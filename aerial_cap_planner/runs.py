"""Many independent runs spread over the machine's cores in separate processes, with a progress bar.

Each worker process builds its own problem (OMPL objects do not pickle; numba kernels load from the cache),
then runs jobs; results come back as plain dicts and numpy arrays.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
import time
from typing import Callable, Iterable


class Progress:
    """A one-line progress bar on stderr (a line per update when stderr is not a terminal)."""

    def __init__(self, total: int, label: str, stream=sys.stderr):
        self.total, self.label, self.stream = total, label, stream
        self.done = 0
        self.began = time.perf_counter()
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._draw()

    def advance(self, note: str = "") -> None:
        self.done += 1
        self._draw(note)

    def _draw(self, note: str = "") -> None:
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        elapsed = time.perf_counter() - self.began
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        line = (f"{self.label} [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} "
                f"{elapsed:5.1f} s elapsed" + (f", ~{eta:.0f} s left" if self.done else "")
                + (f"  {note}" if note else ""))
        if self.tty:
            self.stream.write("\r" + line.ljust(100))
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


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
        return {"mean": None, "std": None, "median": None, "n": 0}
    return {"mean": float(array.mean()), "std": float(array.std(ddof=1)) if array.size > 1 else 0.0,
            "median": float(np.median(array)), "n": int(array.size)}
