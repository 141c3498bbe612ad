"""Progress on stderr for every long command.

On a terminal a tqdm bar. On a file or a pipe (a batch job, ``nohup``, CI) tqdm's redrawn line is
unreadable, so a plain line instead: one at the start, then one every 10 % of the work or every
30 s, whichever comes first (a timer thread keeps the 30 s going while one long item runs), and one
at the end.
"""
from __future__ import annotations

import sys
import threading
import time

LINE_EVERY_S = 30.0
LINE_EVERY_FRACTION = 0.1
ANNOUNCE_AFTER_S = 1.0


def progress_bar(total: int | None, desc: str, unit: str = "it", initial: int = 0, enabled: bool = True,
                 file=None):
    """A bar with tqdm's ``update``, ``set_postfix[_str]`` and ``close`` (also a context manager):
    tqdm on a terminal, `LineProgress` on a file or pipe, a do-nothing bar when not `enabled`."""
    file = sys.stderr if file is None else file
    if not enabled:
        return _NoBar()
    if _isatty(file):
        from tqdm import tqdm
        return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=file, dynamic_ncols=True)
    return LineProgress(total, desc, unit, initial, file)


def _isatty(file) -> bool:
    try:
        return bool(file.isatty())
    except (AttributeError, ValueError):
        return False


class _NoBar:
    def update(self, n=1):
        pass

    def set_postfix_str(self, s="", refresh=True):
        pass

    def set_postfix(self, refresh=True, **values):
        self.set_postfix_str(", ".join(f"{k}={v}" for k, v in values.items()), refresh)

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LineProgress(_NoBar):
    """Plain progress lines: ``desc: 5/50 chunk (10 %), 3 s elapsed, about 27 s left``."""

    def __init__(self, total, desc, unit="it", initial=0, file=None, every_s=LINE_EVERY_S):
        self.total = total if total else None
        self.desc, self.unit, self.n, self.file = desc, unit, int(initial), file or sys.stderr
        self.every_s = every_s
        self._start_n = self.n
        self._postfix = ""
        self._t0 = time.perf_counter()
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._next_step = self._step_of(self.n) + 1
        self._line()
        self._timer = threading.Thread(target=self._tick, name=f"progress {desc}", daemon=True)
        self._timer.start()

    def _step_of(self, n) -> int:
        return int(n / self.total / LINE_EVERY_FRACTION + 1e-9) if self.total else 0

    def update(self, n=1):
        with self._lock:
            self.n += n
            if self.total and self._step_of(self.n) >= self._next_step:
                self._next_step = self._step_of(self.n) + 1
                self._line_locked()

    def set_postfix_str(self, s="", refresh=True):
        self._postfix = str(s)

    def close(self):
        if self._closed.is_set():
            return
        self._closed.set()
        with self._lock:
            if self.total and self.n != self._last_n:
                self._line_locked()
            self._write(f"{self.desc}: done in {self._elapsed():.0f} s")

    def _tick(self):
        while not self._closed.wait(max(0.05, self.every_s - (time.perf_counter() - self._last_t))):
            with self._lock:
                if not self._closed.is_set() and time.perf_counter() - self._last_t >= self.every_s:
                    self._line_locked()

    def _line(self):
        with self._lock:
            self._line_locked()

    def _line_locked(self):
        el = self._elapsed()
        if self.total:
            text = f"{self.desc}: {self.n}/{self.total} {self.unit} ({100.0 * self.n / self.total:.0f} %), "
        else:
            text = f"{self.desc}: {self.n} {self.unit}, " if self.n else f"{self.desc}: running, "
        text += f"{el:.0f} s elapsed"
        done = self.n - self._start_n
        if self.total and 0 < done and self.n < self.total:
            text += f", about {el / done * (self.total - self.n):.0f} s left"
        if self._postfix:
            text += f" [{self._postfix}]"
        self._write(text)
        self._last_t, self._last_n = time.perf_counter(), self.n

    def _elapsed(self) -> float:
        return time.perf_counter() - self._t0

    def _write(self, text):
        try:
            self.file.write(text + "\n")
            self.file.flush()
        except (OSError, ValueError):
            pass                 # a closed or full log must not stop the run


def compile_simulator(file=None) -> float:
    """Compile (or load from numba's disk cache) the simulator's kernels before a command starts
    its progress; a cold compile (tens of seconds, after an install or a change of the kernels) is
    announced by a line, a cache load (under a second) is not. Returns the seconds spent."""
    from .simulate import _ensure_compiled
    file = sys.stderr if file is None else file
    t0 = time.perf_counter()

    def announce():
        file.write("cage-env: compiling the simulator's kernels (numba, once after an install; "
                   "later runs load them from the cache)\n")
        file.flush()

    timer = threading.Timer(ANNOUNCE_AFTER_S, announce)
    timer.daemon = True
    timer.start()
    try:
        _ensure_compiled()
    finally:
        timer.cancel()
    spent = time.perf_counter() - t0
    if spent >= ANNOUNCE_AFTER_S:
        file.write(f"cage-env: kernels compiled in {spent:.0f} s\n")
        file.flush()
    return spent
