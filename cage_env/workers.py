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


# --------------------------------------------------------------------------- signals
#: Exit code of a command stopped by SIGINT or SIGTERM (`cage_env.cli.app.run`): finished work
#: is kept, the work in flight is stopped (a search marks its trials in flight FAIL "interrupted").
INTERRUPTED_EXIT = 130


def raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def terminate_as_interrupt():
    """Within the block, SIGTERM (what a supervisor or a batch scheduler sends to the process it
    started) raises KeyboardInterrupt as Ctrl-C does, so that a command stops its workers and
    keeps its finished work. Only in the main thread (elsewhere a no-op)."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def watch_parent(signum=None, interval_s: float = 0.5) -> None:
    """In a worker process: a daemon thread that sends `signum` (default SIGTERM) to this
    process once its parent is gone (killed with SIGKILL, say), so that no worker outlives
    the command that started it."""
    import signal
    import threading
    import time
    parent = os.getppid()
    sig = signal.SIGTERM if signum is None else signum

    def watch():
        while True:
            time.sleep(interval_s)
            if os.getppid() != parent:
                os.kill(os.getpid(), sig)
                return
    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def pool_worker_init() -> None:
    """Initializer of a pool worker: one thread, and no life beyond its parent's."""
    pin_threads()
    watch_parent()


def _interrupt_then_exit(signum, frame):
    import threading
    t = threading.Timer(2.0, os._exit, (INTERRUPTED_EXIT,))   # no next task after the interrupted one
    t.daemon = True
    t.start()
    raise KeyboardInterrupt(f"signal {signum}")


def interruptible_worker_init() -> None:
    """Initializer of a pool worker whose task records its own interruption (a search marks its
    trial in flight FAIL "interrupted"): SIGTERM raises KeyboardInterrupt in the task, and the
    worker exits 2 s later instead of taking another task; as `pool_worker_init` otherwise."""
    import signal
    pool_worker_init()
    signal.signal(signal.SIGTERM, _interrupt_then_exit)


def stop_pool(executor, timeout_s: float = 5.0) -> None:
    """Stop a `ProcessPoolExecutor` at once: cancel what has not started, terminate the worker
    processes (their runs in flight are lost, not stored), wait up to `timeout_s` for them, then
    kill what is left."""
    import time
    procs = list((getattr(executor, "_processes", None) or {}).values())
    # futures cancelled by the caller must not be in the pool's table when it finds its workers
    # gone: Python 3.11's executor would set an exception on them and print a traceback
    pending = getattr(executor, "_pending_work_items", None)
    if isinstance(pending, dict):
        for key, item in list(pending.items()):
            if item.future.cancel() or item.future.cancelled():
                pending.pop(key, None)
    for p in procs:
        try:
            p.terminate()
        except (OSError, AttributeError):
            pass
    end = time.monotonic() + timeout_s
    for p in procs:
        p.join(max(0.0, end - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)
    try:
        executor.shutdown(wait=False, cancel_futures=True)
    except Exception:  # noqa: BLE001 - a broken pool has nothing left to shut down
        pass


@contextlib.contextmanager
def process_pool(max_workers: int, mp_context=None, initializer=None, initargs=()):
    """A `ProcessPoolExecutor` (spawn by default; workers in `pool_worker_init` unless
    `initializer` is given) that is stopped at once (`stop_pool`) when the block is left by an
    exception, KeyboardInterrupt included, and shut down normally otherwise."""
    import concurrent.futures as cf
    import multiprocessing as mp
    ex = cf.ProcessPoolExecutor(max_workers=max_workers, mp_context=mp_context or mp.get_context("spawn"),
                                initializer=initializer or pool_worker_init, initargs=initargs)
    try:
        yield ex
    except BaseException:
        stop_pool(ex)
        raise
    else:
        ex.shutdown(wait=True)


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
                                    initializer=pool_worker_init)
        try:
            yield ex, 2 * workers, {"executor": "processes", "workers": workers}
        except BaseException:           # Ctrl-C, SIGTERM, an error: the workers stop now
            stop_pool(ex)
            raise
        else:
            ex.shutdown(wait=True)
