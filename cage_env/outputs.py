"""Output paths, checked before a command runs: a result that cannot be written is refused at the
start (InputError naming the flag), not lost after minutes of simulation.

The check probes rather than asks: ``os.access`` answers for permission bits only, and says
yes to root on file systems that take no new files (``/proc``, ``/sys``). So an output folder
is created (with any missing parents) and a probe file is written in it and removed; an output
file's folder is created and the file opened for appending (an existing one is not changed),
or created and removed. A probe that fails removes the folders it created and is an InputError
naming the flag; one that succeeds leaves the output folder in place, for the command to write.

Then the command's own output folder (`cage_env.owned.OWNERS`) is claimed: marked as its own,
or refused where it holds files that are not (`cage_env.owned.claim`).
"""
from __future__ import annotations

import os
import uuid
from pathlib import Path

from .errors import InputError

#: Flags (argparse dests) that name an output folder, and those that name an output file; a
#: database URL (``scheme://...``) in a file flag is not a path and is not checked here.
OUTPUT_DIR_FLAGS = ("save", "out", "plots")
OUTPUT_FILE_FLAGS = ("storage",)


def _flag(field: str) -> str:
    return field.replace("_", "-")


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _make_dirs(field: str, p: Path) -> list[Path]:
    """Create `p` and its missing parents; returns those created, outermost first. On failure
    the ones created are removed and the InputError names the flag."""
    chain = []
    q = p
    while not os.path.lexists(q):
        chain.append(q)
        if q.parent == q:
            break
        q = q.parent
    if os.path.lexists(q) and not q.is_dir():
        raise InputError(field, f"cannot create {p}: {q} is not a folder")
    made: list[Path] = []
    try:
        for d in reversed(chain):
            try:
                os.mkdir(d)
            except FileExistsError:     # a '..' component, or a concurrent creator
                if not d.is_dir():
                    raise
                continue
            made.append(d)
    except OSError as exc:
        _remove(made)
        raise InputError(field, f"cannot create {p}: {_why(exc)}") from None
    return made


def _remove(made: list[Path]) -> None:
    for d in reversed(made):
        try:
            os.rmdir(d)
        except OSError:
            pass


def check_output_dir(field: str, path) -> Path:
    """An output folder, probed: created if missing, then a file written in it and removed.
    Returns the path; the folder exists afterwards."""
    return _probe_dir(field, path)[0]


def _probe_dir(field: str, path) -> tuple[Path, list[Path]]:
    if path is None or not str(path).strip():
        raise InputError(field, f"give a folder path (--{_flag(field)} is empty)")
    p = Path(path)
    if os.path.lexists(p) and not p.is_dir():
        raise InputError(field, f"{p} exists and is not a folder")
    made = _make_dirs(field, p)
    probe = p / f".tmp-probe-{uuid.uuid4().hex[:8]}"
    try:
        with open(probe, "xb") as fh:
            fh.write(b"probe")
        os.unlink(probe)
    except OSError as exc:
        _remove(made)
        raise InputError(field, f"cannot write into {p}: {_why(exc)}") from None
    return p, made


def check_output_file(field: str, path) -> Path:
    """An output file, probed: an existing regular file opened for appending (unchanged), or a
    new one created and removed in its folder (created if missing). Returns the path."""
    if path is None or not str(path).strip():
        raise InputError(field, f"give a file path (--{_flag(field)} is empty)")
    p = Path(path)
    if p.exists() or p.is_symlink():
        if p.is_dir():
            raise InputError(field, f"{p} is a folder; give a file path")
        if not p.is_file():
            raise InputError(field, f"{p} is not a regular file")
        try:
            with open(p, "ab"):
                pass
        except OSError as exc:
            raise InputError(field, f"{p} is not writable: {_why(exc)}") from None
        return p
    made = _make_dirs(field, p.parent)
    try:
        with open(p, "xb"):
            pass
        os.unlink(p)
    except OSError as exc:
        _remove(made)
        raise InputError(field, f"cannot create {p}: {_why(exc)}") from None
    return p


def make_output_dir(field: str, path) -> Path:
    """Create an output folder (and its parents) when a command starts writing; a path that is a
    file, or one that cannot be created, is an InputError naming the flag."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(field, f"{p} is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(field, f"cannot create {p}: {_why(exc)}") from None
    return p


def check_outputs(args) -> None:
    """Probe the output flags of a parsed command line (`OUTPUT_DIR_FLAGS`, `OUTPUT_FILE_FLAGS`),
    then claim the command's own output folder (`cage_env.owned.claim`). Runs before any work."""
    from .owned import OWNERS, claim, command_name
    made: list[Path] = []           # folders the probes created: removed again if a check fails
    try:
        for name in OUTPUT_DIR_FLAGS:
            v = getattr(args, name, None)
            if v is not None:
                made += _probe_dir(name, v)[1]
        for name in OUTPUT_FILE_FLAGS:
            v = getattr(args, name, None)
            if v is not None and "://" not in str(v):
                check_output_file(name, v)
        cmd = command_name(args)
        owner = OWNERS.get(cmd)
        if owner is not None and getattr(args, owner.field, None) is not None:
            claim(cmd, owner.field, getattr(args, owner.field), overwrite=bool(getattr(args, "overwrite", False)))
    except InputError:
        _remove(made)
        raise
    args._made_outputs = made


def undo_outputs(args) -> None:
    """Remove the folders `check_outputs` created for a command that was then refused (bad input
    found after the output check): each only if it holds nothing but the command's marker."""
    from .owned import MARKER
    for d in reversed(getattr(args, "_made_outputs", [])):
        try:
            if {p.name for p in d.iterdir()} <= {MARKER}:
                (d / MARKER).unlink(missing_ok=True)
                os.rmdir(d)
        except OSError:
            pass
