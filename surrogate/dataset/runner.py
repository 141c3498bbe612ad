"""Run simulations on a `concurrent.futures`-style executor and store them as they finish.

- local (default): `ProcessPoolExecutor` with the spawn start method, K workers. The parent
  warms the numba cache (`cage_env.progress.compile_simulator()`) first so that the workers load the
  compiled kernels instead of compiling them; NUMBA_NUM_THREADS, OMP_NUM_THREADS,
  MKL_NUM_THREADS (and OPENBLAS_NUM_THREADS) are 1 in the workers' environment from the
  start (set in the parent's environment while the pool lives and again by the worker
  initializer, before numba is imported there).
- Dask: ``dask.distributed.Client(address).get_executor()`` (a concurrent.futures executor);
  each task pins the threads of its worker process the same way before importing numba.
- ``workers=0``: in this process, one run after the other (for the API and debugging).

At most `2 × workers` runs are in flight; each finished run goes to the store's journal at
once, so an interrupted build loses only the runs in flight.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import sys
import time

from cage_env.workers import pin_threads, pool_worker_init, single_threaded_children, stop_pool


def _init_worker() -> None:
    pool_worker_init()


def run_spec(spec: dict) -> dict:
    """Simulate one run. `spec`: family, run_id, the input columns, duration, settle, seed,
    sobol_index, source. Returns the dataset row; a run the physics could not complete
    (`SimulationError`: divergence, no equilibrium, an infeasible design...) is a row with
    status "failed" and the reason. Any other exception propagates: it is a defect, and the
    build stops without storing a row for it."""
    pin_threads()
    import math
    from cage_env.errors import SimulationError
    from cage_env.metrics import METRIC_KEYS
    from cage_env.simulate import PHYSICS_VERSION
    from cage_env import __version__
    from ..families import design_condition_from_row
    row = dict(spec)
    fam = row.pop("family")
    row.update(seed=int(spec["seed"]), physics_version=PHYSICS_VERSION, version=__version__)
    t0 = time.perf_counter()
    try:
        from cage_env.simulate import simulate
        bearing, design, cond = design_condition_from_row(fam, spec)
        res = simulate(bearing, design, cond, duration=float(spec["duration"]), settle=float(spec["settle"]),
                       seed=int(spec["seed"]))
        row.update({k: float(res.metrics.get(k, math.nan)) for k in METRIC_KEYS})
        row.update(status=res.status, reason=res.reason or "", wall_s=float(res.meta.get("wall_s", 0.0)),
                   steps=int(res.meta.get("steps", -1)), rhs_evals=int(res.meta.get("rhs_evals", -1)))
    except SimulationError as exc:
        row.update({k: math.nan for k in METRIC_KEYS})
        row.update(status="failed", reason=f"{exc.kind}: {exc.reason}"[:500], wall_s=time.perf_counter() - t0,
                   steps=-1, rhs_evals=-1)
    return row


class SerialExecutor(cf.Executor):
    """concurrent.futures executor that runs each task at submit time, in this process."""

    def submit(self, fn, /, *args, **kwargs):
        f = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:    # noqa: BLE001
            f.set_exception(exc)
        return f


#: The most local worker processes (as for searches); a cluster takes a scheduler address.
MAX_WORKERS = 64


def check_executor(workers=1, scheduler: str | None = None) -> None:
    """Refuse, before anything is created, a worker count outside 0..MAX_WORKERS or a scheduler
    address Dask cannot parse (InputError naming ``workers`` or ``scheduler``)."""
    from cage_env.errors import InputError
    if scheduler is not None:
        try:
            from distributed.comm import parse_address
            from distributed.comm.addressing import parse_host_port
        except ImportError:
            raise InputError("scheduler", "--scheduler needs dask[distributed]: pip install 'dask[distributed]'") from None
        try:
            scheme, loc = parse_address(str(scheduler))
            if scheme in ("tcp", "tls"):
                parse_host_port(loc)
        except (ValueError, TypeError) as exc:
            raise InputError("scheduler", f"{scheduler!r} is not a scheduler address ({exc}); "
                                          f"expected tcp://HOST:PORT") from None
        return
    if isinstance(workers, bool) or int(workers) != workers or not 0 <= int(workers) <= MAX_WORKERS:
        raise InputError("workers", f"expected 0 to {MAX_WORKERS} local worker processes, got {workers!r}")


@contextlib.contextmanager
def make_executor(workers: int = 1, scheduler: str | None = None):
    """Yields (executor, slots, description). slots: how many runs to keep in flight."""
    check_executor(workers, scheduler)
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            from cage_env.errors import InputError
            raise InputError("scheduler", "--scheduler needs dask[distributed]: pip install 'dask[distributed]'") from None
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as exc:
            from cage_env.errors import InputError
            raise InputError("scheduler", f"cannot connect to {scheduler}: {exc}") from None
        try:
            nthreads = sum(client.nthreads().values()) or 1
            ex = client.get_executor(pure=False)
            yield ex, 2 * nthreads, {"executor": "dask", "scheduler": scheduler, "worker_threads": nthreads}
        finally:
            client.close()
        return
    workers = int(workers)
    from cage_env.progress import compile_simulator
    compile_simulator()             # here, announced, and not once per worker
    if workers <= 0:
        yield SerialExecutor(), 1, {"executor": "serial", "workers": 0}
        return
    import multiprocessing as mp
    with single_threaded_children():
        ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                    initializer=_init_worker)
        try:
            yield ex, 2 * workers, {"executor": "processes", "workers": workers}
        except BaseException:           # Ctrl-C, SIGTERM, an error: the workers stop now
            stop_pool(ex)
            raise
        else:
            ex.shutdown(wait=True)


def run_all(specs: list[dict], executor, slots: int, on_result, progress=None) -> int:
    """Submit `specs` keeping at most `slots` in flight; call on_result(row) as each finishes.
    Returns the number of finished runs. `progress`: a tqdm-like bar (update(1)) or None."""
    it = iter(specs)
    inflight = set()
    done_n = 0

    def fill():
        while len(inflight) < slots:
            try:
                s = next(it)
            except StopIteration:
                return
            inflight.add(executor.submit(run_spec, s))

    try:
        fill()
        while inflight:
            done, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
            for f in done:
                inflight.discard(f)
                try:
                    row = f.result()
                except cf.process.BrokenProcessPool as exc:
                    raise RuntimeError(f"a dataset worker process died ({exc}); the {len(inflight) + 1} runs "
                                       f"in flight were not stored, finished runs are kept") from exc
                on_result(row)
                done_n += 1
                if progress is not None:
                    progress.update(1)
            fill()
    finally:
        for f in inflight:
            f.cancel()
    return done_n
