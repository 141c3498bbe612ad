"""Output folders a command owns: marked, resumed without a flag, replaced only on request.

A command that writes a folder marks it with `MARKER`, a small JSON file naming the command.
Before any work (`claim`, called by `cage_env.outputs.check_outputs`):

- a missing or empty folder (the marker aside) is taken: the marker is written;
- a folder marked by the same command is its own: a ``resume`` command continues it (a dataset
  build, a search, a reproduction, a validation study) and a ``rerun`` command rewrites its own
  files in it (a simulation's result, plots); a ``replace`` command (a trained model or policy)
  refuses to replace a finished one (its `Owner.finished` file is there) unless ``--overwrite``
  is given;
- a folder written before markers existed is recognised by its `Owner.signature` files (a
  dataset's ``_manifest.json``, a model's ``model.json``) and adopted: it gets the marker;
- any other non-empty folder, and one marked by another command, is refused (InputError naming
  the flag): the command would mix its files with files it does not own.

Under ``--overwrite`` too, a command writes only its own files, each atomically
(`atomic_write`): other files in the folder, and the folder's mode, are left as they were.
"""
from __future__ import annotations

import json
import os
import uuid
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

MARKER = ".cage-env-output.json"
MARKER_FORMAT = "cage-env-output"


@dataclass(frozen=True)
class Owner:
    field: str                      # the flag (argparse dest) naming the folder
    policy: str                     # "resume", "rerun" or "replace"
    signature: tuple = ()           # names (globs) that an unmarked folder of this command holds
    finished: tuple = ()            # "replace": the names that make the folder a finished output


#: Every command that writes an output folder (tests/test_integrity.py checks the parser
#: against this table).
OWNERS = {
    "geometry": Owner("save", "rerun", ("*.stl",)),
    "simulate": Owner("save", "rerun", ("result.json", "series.npz")),
    "dataset build": Owner("out", "resume", ("_manifest.json",)),
    "dataset replicate": Owner("out", "resume", ("seed-*",)),
    "reproduce": Owner("out", "resume", ("runs.json",)),
    "validate": Owner("out", "resume", ("cases",)),
    "search": Owner("out", "resume", ("search.json",)),
    "search-benchmark": Owner("out", "rerun", ("benchmark.json", "*.journal")),
    "rl train": Owner("out", "replace", ("policy.zip", "config.json"), ("policy.zip",)),
    "rl benchmark": Owner("out", "resume", ("benchmark.json", "policies", "traces")),
    "surrogate train": Owner("out", "replace", ("model.json",), ("model.json",)),
    "surrogate evaluate": Owner("plots", "rerun", ("evaluation.json",)),
}


def command_name(args) -> str | None:
    """'surrogate train' of a parsed command line (its command and sub-command words)."""
    cmd = getattr(args, "command", None)
    if cmd is None:
        return None
    sub = getattr(args, f"{cmd.replace('-', '_')}_command", None)
    return f"{cmd} {sub}" if sub else cmd


def read_marker(folder, field: str = "out") -> dict | None:
    """The marker of `folder` as a dict with a ``command``, or None where there is none; a
    marker that is not such a JSON object is an InputError (the folder's owner is unknown)."""
    p = Path(folder) / MARKER
    if not p.is_file():
        return None
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(field, f"{p}: not a readable JSON marker ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("command"), str):
        raise InputError(field, f"{p}: field 'command' missing; the folder's owner is unknown")
    return doc


def atomic_write(path, data: bytes | str) -> None:
    """Write `data` to a temporary sibling of `path`, then rename it over `path`: a reader (or
    a failure half-way) sees the old file or the new one, never a mix."""
    path = Path(path)
    tmp = path.with_name(f".tmp-{uuid.uuid4().hex[:8]}-{path.name}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_marker(folder, command: str) -> None:
    atomic_write(Path(folder) / MARKER, json.dumps({"format": MARKER_FORMAT, "command": command}) + "\n")


def _matches(folder: Path, names) -> list[str]:
    return sorted({p.name for n in names for p in folder.glob(n)})


def claim(command: str, field: str, folder, overwrite: bool = False) -> Path:
    """Check that `command` may write `folder` (see the module docstring) and mark it as its
    own. `folder` must exist (the output check has created it). Returns the path."""
    owner = OWNERS[command]
    d = Path(folder)
    flag = "--" + field.replace("_", "-")
    marker = read_marker(d, field)
    others = [p.name for p in d.iterdir() if p.name != MARKER]
    if marker is not None and marker["command"] != command:
        raise InputError(field, f"{d} is the output of `cage-env {marker['command']}`, not of "
                                f"`cage-env {command}`; give a new or empty folder")
    if marker is None and others and not _matches(d, owner.signature):
        shown = ", ".join(sorted(others)[:3]) + (", ..." if len(others) > 3 else "")
        raise InputError(field, f"{d} is not empty ({shown}) and is not an output of `cage-env {command}`; "
                                f"give a new or empty folder ({flag})")
    done = _matches(d, owner.finished) if owner.policy == "replace" else []
    if done and not overwrite:
        raise InputError(field, f"{d} already holds a finished output of `cage-env {command}` "
                                f"({', '.join(done)}); give --overwrite to replace it, or a new folder")
    if marker is None:
        write_marker(d, command)
    return d
