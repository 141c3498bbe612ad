"""Progress in logs: where stderr is a file or a pipe, plain lines at the start, every 10 % or every
30 s, and at the end; a cold numba compile is announced."""
import io
import os
import re
import subprocess
import sys
import time

from cage_env import progress as prog

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_line_every_tenth_and_at_start_and_end():
    f = io.StringIO()
    bar = prog.progress_bar(50, "job", "run", file=f)
    assert isinstance(bar, prog.LineProgress)
    assert f.getvalue().splitlines() == ["job: 0/50 run (0 %), 0 s elapsed"]
    for _ in range(50):
        bar.update(1)
    bar.set_postfix(ok=50, failed=0)
    bar.close()
    lines = f.getvalue().splitlines()
    pct = [int(m.group(1)) for m in (re.search(r"\((\d+) %\)", x) for x in lines) if m]
    assert pct == list(range(0, 101, 10))
    assert lines[-1].startswith("job: done in ")


def test_a_line_every_interval_while_nothing_finishes():
    f = io.StringIO()
    bar = prog.LineProgress(8, "validate", "case", file=f, every_s=0.2)
    time.sleep(0.7)
    bar.close()
    lines = [x for x in f.getvalue().splitlines() if "0/8" in x]
    assert len(lines) >= 3, f.getvalue()


def test_terminal_gets_tqdm_and_disabled_prints_nothing():
    class Tty(io.StringIO):
        def isatty(self):
            return True
    t = Tty()
    bar = prog.progress_bar(3, "x", file=t)
    assert type(bar).__module__.startswith("tqdm")
    bar.close()
    f = io.StringIO()
    bar = prog.progress_bar(3, "x", file=f, enabled=False)
    bar.update(3)
    bar.close()
    assert f.getvalue() == ""


def test_cold_compile_is_announced_and_a_cache_load_is_not(monkeypatch):
    from cage_env import simulate
    monkeypatch.setattr(prog, "ANNOUNCE_AFTER_S", 0.1)
    monkeypatch.setattr(simulate, "_ensure_compiled", lambda: time.sleep(0.3))
    f = io.StringIO()
    prog.compile_simulator(f)
    assert "compiling the simulator's kernels" in f.getvalue() and "compiled in" in f.getvalue()
    monkeypatch.setattr(simulate, "_ensure_compiled", lambda: 0.0)
    f = io.StringIO()
    prog.compile_simulator(f)
    assert f.getvalue() == ""


def _cli_stderr(*argv):
    env = dict(os.environ, PYTHONPATH=REPO)
    p = subprocess.run([sys.executable, "-m", "cage_env", *argv], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    return p.stderr


def test_simulate_to_a_pipe_prints_plain_lines():
    err = _cli_stderr("simulate", "--duration", "0.02")
    assert "simulate 7005C window: 5/50 chunk (10 %)" in err
    assert "simulate 7005C window: done in" in err
    assert "\r" not in err


def test_rl_train_to_a_pipe_prints_plain_lines(tmp_path):
    err = _cli_stderr("rl", "train", "--env", "window", "--algo", "ppo", "--timesteps", "200",
                      "--backend", "surrogate", "--out", str(tmp_path / "p"))
    pct = re.findall(r"rl train ppo window: \d+/200 step \((\d+) %\)", err)
    assert pct[0] == "0" and pct[-1] == "100" and len(pct) >= 10, err
    assert "\r" not in err
