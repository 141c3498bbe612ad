"""Worker processes, one thread each (so that K workers use K cores and not K × threads), and
the executors that run simulations on them (`make_executor`: a spawn pool of K processes, a
Dask cluster, or this process), for datasets, reproduction studies and benchmarks alike."""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import sys

THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def pin_threads() -> None:
    """One thread for OpenMP, MKL, OpenBLAS and torch in this process, and numba too in its children."""
    # numba's own thread pool is left alone: no kernel here is parallel, and launching the pool
    # would freeze its size, so that numba (which re-reads NUMBA_NUM_THREADS at every compile)
    # raises once a parent restores its own value (`single_threaded_children`).
    for v in THREAD_VARS:
        os.environ[v] = "1"
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


@contextlib.contextmanager
def single_threaded_children():
    """Within the block, processes started inherit one-thread settings; the parent's are restored after."""
    saved = {v: os.environ.get(v) for v in THREAD_VARS}
    for v in THREAD_VARS:
        os.environ[v] = "1"
    try:
        yield
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old


def _init_worker() -> None:
    pin_threads()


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
        except BaseException:
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        else:
            ex.shutdown(wait=True)
