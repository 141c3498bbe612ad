"""Command-line contract: bad input exits 2 with a short message naming the field; loads default to 0."""
import subprocess
import sys

import pytest

from cage_env.cli import build_parser

BAD = [
    (["simulate", "--fa", "nan", "--fr", "1"], "fa"),
    (["simulate", "--fa", "50", "--fr", "inf"], "fr"),
    (["simulate", "--fa", "50", "--fr", "100", "--duration", "-1"], "duration"),
    (["simulate", "--bearing", "nope", "--fa", "1"], "bearing"),
    (["simulate", "--layout", "CRQ"], "layout"),
    (["simulate", "--bearing", "6207", "--crown", "R=5.8"], "crown"),
    (["simulate", "--bearing", "6207", "--crown", "R=5.8,H=9,L=2.2,Rz=7.5"], "crown.H"),
    (["geometry", "--bearing", "7005C", "--layout", "diamond"], "layout"),
    (["quasistatic", "--bearing", "7005C", "--fa", "50", "--fr", "-5"], "fr"),
]


@pytest.mark.parametrize("argv,field", BAD)
def test_bad_input_exits_2_with_short_message(argv, field, tmp_path):
    p = subprocess.run([sys.executable, "-m", "cage_env", *argv], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert 1 <= len(lines) <= 3
    assert field in p.stderr
    assert "Traceback" not in p.stderr


def test_malformed_bearing_file_exits_2(tmp_path):
    f = tmp_path / "b.toml"
    f.write_text("name = 'x'\n[rings\n")
    p = subprocess.run([sys.executable, "-m", "cage_env", "quasistatic", "--bearing", str(f), "--fa", "10"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "bearing" in p.stderr and len(p.stderr.strip().splitlines()) <= 3


def test_loads_default_to_zero():
    """The README's crown example gives no --fa: an absent load is zero, not an error."""
    args = build_parser(["simulate"]).parse_args(["simulate", "--bearing", "6207", "--fr", "2000", "--rpm", "20000"])
    assert args.fa == 0.0 and args.fr == 2000.0


def test_surrogate_predict_has_no_seed():
    """No run is made: a seed would change nothing, so the flag is not offered."""
    p = subprocess.run([sys.executable, "-m", "cage_env", "surrogate", "predict", "--seed", "1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "unrecognized arguments: --seed" in p.stderr
    h = subprocess.run([sys.executable, "-m", "cage_env", "simulate", "--help"], capture_output=True, text=True,
                       timeout=120).stdout
    assert "manufacturing scatter" in " ".join(h.split()) and "jitter" not in h


def test_a_warning_is_printed_once_per_command(capsys):
    from cage_env.cli.app import _SHOWN, _one_line_warning
    _SHOWN.clear()
    for _ in range(3):
        _one_line_warning(UserWarning("same cause"), UserWarning, "f.py", 1)
    assert capsys.readouterr().err.count("same cause") == 1
