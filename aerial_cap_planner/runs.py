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


BACKENDS = ("processes", "ray")


def add_backend_arguments(parser) -> None:
    """--processes, --backend and --address of the commands that run campaigns (benchmark, compare)."""
    parser.add_argument("--processes", type=int, default=None,
                        help="worker processes (default: one per core; with --backend ray: one per CPU Ray offers)")
    parser.add_argument("--backend", choices=BACKENDS, default="processes",
                        help="processes: a multiprocessing pool on this machine (default); ray: Ray workers "
                             "(pip install '.[ray]'), a local Ray instance unless --address is given")
    parser.add_argument("--address", default=None,
                        help="--backend ray: the Ray cluster to join (e.g. ray://head:10001 or auto)")


def run_parallel(jobs: list, init: Callable, init_args: tuple, work: Callable, label: str,
                 note: Callable[[dict], str] | None = None, processes: int | None = None,
                 backend: str = "processes", address: str | None = None) -> list[dict]:
    """Results of work(job) for every job (in job order). `init(*init_args)` runs once per worker process (or
    Ray actor); both must be importable module-level functions."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    progress = Progress(len(jobs), label)
    results: list[dict | None] = [None] * len(jobs)
    if backend == "ray":
        return _run_ray(jobs, init, init_args, work, progress, note, processes, address, results)
    processes = processes or workers(len(jobs))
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


class _RayWorker:
    """What one Ray actor holds: its own problem, built once by `init` as a pool worker's is."""

    def __init__(self, init: Callable, init_args: tuple):
        init(*init_args)

    def run(self, work: Callable, i: int, job):
        return i, work(job)


def _run_ray(jobs, init, init_args, work, progress, note, processes, address, results) -> list[dict]:
    """The same jobs on Ray actors, one job in flight per actor, results in job order."""
    try:
        import ray
    except ImportError:
        raise SystemExit("aerial-cap: --backend ray needs Ray: pip install '.[ray]' (or pip install ray)") from None
    started_here = not ray.is_initialized()
    if started_here:
        options = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        if address is None:
            options["num_cpus"] = processes or os.cpu_count() or 1
        ray.init(address=address, **options)
    try:
        n_actors = max(1, min(len(jobs), processes or int(ray.available_resources().get("CPU", 1))))
        actor = ray.remote(num_cpus=1)(_RayWorker)
        actors = [actor.remote(init, init_args) for _ in range(n_actors)]
        queue = list(enumerate(jobs))
        running = {}
        for a in actors:
            if queue:
                i, job = queue.pop(0)
                running[a.run.remote(work, i, job)] = a
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            a = running.pop(done[0])
            i, result = ray.get(done[0])
            results[i] = result
            progress.advance(note(result) if note else "")
            if queue:
                j, job = queue.pop(0)
                running[a.run.remote(work, j, job)] = a
        return results
    finally:
        if started_here:
            ray.shutdown()


def summarize(values: Iterable[float]) -> dict:
    import numpy as np
    array = np.asarray(list(values), dtype=float)
    if array.size == 0:
        return {"mean": None, "std": None, "median": None, "min": None, "p90": None, "max": None, "n": 0}
    return {"mean": float(array.mean()), "std": float(array.std(ddof=1)) if array.size > 1 else 0.0,
            "median": float(np.median(array)), "min": float(array.min()), "p90": float(np.percentile(array, 90)),
            "max": float(array.max()), "n": int(array.size)}
