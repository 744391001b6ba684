"""Campaign back ends (runs.run_parallel): the multiprocessing pool and Ray give every job's result in job order,
with each worker's problem built once."""
import os
import sys
import types
from pathlib import Path

import pytest

from aerial_cap_planner import runs

_INITS = []


def _init(tag):
    _INITS.append((os.getpid(), tag))


def _work(job):
    return {"job": job, "square": job * job, "inits": len(_INITS), "pid": os.getpid()}


class _FakeRay(types.ModuleType):
    """Just enough of Ray's API, run in this process: actors are objects, remote calls run when waited on, in the
    order of submission; what it records lets the test check the scheduling."""

    def __init__(self):
        super().__init__("ray")
        self.started = self.stopped = False
        self.in_flight_max = 0
        self._pending = []

    def is_initialized(self):
        return self.started and not self.stopped

    def init(self, address=None, **options):
        self.started, self.options, self.address = True, options, address

    def shutdown(self):
        self.stopped = True

    def available_resources(self):
        return {"CPU": 3.0}

    def remote(self, **resources):
        fake = self

        def wrap(cls):
            class Handle:
                def __init__(self, *args):
                    self._obj = cls(*args)
                    self.run = types.SimpleNamespace(remote=self._submit)

                def _submit(self, *args):
                    ref = object()
                    fake._pending.append((ref, self._obj.run, args))
                    fake.in_flight_max = max(fake.in_flight_max, len(fake._pending))
                    return ref

            return types.SimpleNamespace(remote=Handle)
        return wrap

    def wait(self, refs, num_returns=1):
        ref, method, args = self._pending.pop(0)
        self._results = getattr(self, "_results", {})
        self._results[id(ref)] = method(*args)
        return [ref], [r for r in refs if r is not ref]

    def get(self, ref):
        return self._results.pop(id(ref))


def test_ray_backend_gives_every_result_in_job_order_one_job_per_actor(monkeypatch):
    fake = _FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    _INITS.clear()
    jobs = [5, 1, 4, 2, 3, 7, 6]
    results = runs.run_parallel(jobs, _init, ("t",), _work, "fake ray", backend="ray", processes=None)
    assert [r["job"] for r in results] == jobs and all(r["square"] == r["job"] ** 2 for r in results)
    assert len(_INITS) == 3                                 # one problem per actor (3 CPUs offered)
    assert fake.in_flight_max == 3 and fake.started and fake.stopped
    assert fake.options["num_cpus"] == (os.cpu_count() or 1) and fake.address is None


def test_ray_backend_joins_a_cluster_and_takes_processes_as_actors(monkeypatch):
    fake = _FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    _INITS.clear()
    results = runs.run_parallel([1, 2, 3], _init, ("t",), _work, "fake ray", backend="ray", processes=2,
                                address="ray://head:10001")
    assert [r["job"] for r in results] == [1, 2, 3] and len(_INITS) == 2
    assert fake.address == "ray://head:10001" and "num_cpus" not in fake.options


def test_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="backend must be one of processes, ray"):
        runs.run_parallel([1], _init, ("t",), _work, "x", backend="dask")


def test_process_pool_gives_every_result_in_job_order():
    results = runs.run_parallel([3, 1, 2], _init, ("p",), _work, "pool", processes=2)
    assert [r["job"] for r in results] == [3, 1, 2] and [r["square"] for r in results] == [9, 1, 4]
    assert all(r["inits"] == 1 for r in results)            # each worker process built its problem once


@pytest.fixture
def local_ray(monkeypatch):
    """A local Ray instance of two CPUs (Ray is a test dependency: requirements.txt), shut down afterwards."""
    import ray
    # Ray's workers unpickle this module's functions by name: they import it from the test directory. No usage
    # report leaves the machine.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(Path(__file__).parent),
                                                                   os.environ.get("PYTHONPATH")])))
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        yield ray
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_real_ray_runs_the_same_jobs(local_ray):
    results = runs.run_parallel([3, 1, 2, 5], _init, ("r",), _work, "ray", backend="ray")
    assert [r["job"] for r in results] == [3, 1, 2, 5] and [r["square"] for r in results] == [9, 1, 4, 25]
    # Two actors (the instance's two CPUs), each in a Ray worker process of its own that built its problem once.
    pids = {r["pid"] for r in results}
    assert len(pids) == 2 and os.getpid() not in pids
    assert all(r["inits"] == 1 for r in results)
    assert local_ray.is_initialized()                         # joined the instance, left it running
