"""The hidden siblings of a result folder ``NAME``: partial folders
``.NAME.partial-<host>-<pid>-<token>`` and set-aside old results
``.NAME.old-<host>-<pid>-<token>`` - their names, whether their owner
still runs, and the clean-up of what dead runs left (the rules are in
:mod:`granrs.folder`)."""

from __future__ import annotations

import os
import re
import secrets
import shutil
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .checkpoint import has_checkpoint

__all__ = [
    "PARTIAL",
    "ASIDE",
    "RESULT_MARKERS",
    "PartialFolder",
    "Tagged",
    "alive",
    "clean_leftovers",
    "host",
    "is_empty_dir",
    "is_result_folder",
    "own_tag",
    "parse_sibling",
    "partial_folders",
    "remove_tree",
]

#: Files whose presence marks a folder as granrs output (see ``overwrite``).
RESULT_MARKERS = ("summary.json", "sweep.json", "point.json")

PARTIAL = ".partial-"
ASIDE = ".old-"


def host() -> str:
    """This machine's name as it appears in a sibling's name."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", socket.gethostname()) or "host"


def own_tag() -> str:
    """``<host>-<pid>-<token>`` of a sibling this process creates."""
    return f"{host()}-{os.getpid()}-{secrets.token_hex(4)}"


@dataclass(frozen=True)
class Tagged:
    """A hidden sibling of a result folder: partial or set aside."""

    path: Path
    target: str
    kind: str  # "partial" or "aside"
    host: str
    pid: int


def parse_sibling(entry: Path) -> Tagged | None:
    """What the name of ``entry`` says, if it is a sibling's name."""
    name = entry.name
    if not name.startswith("."):
        return None
    for marker, kind in ((PARTIAL, "partial"), (ASIDE, "aside")):
        head, sep, tail = name[1:].rpartition(marker)
        if not sep or not head:
            continue
        pieces = tail.rsplit("-", 2)
        if len(pieces) != 3 or not pieces[1].isdigit():
            continue
        return Tagged(entry, head, kind, pieces[0], int(pieces[1]))
    return None


def alive(owner_host: str, pid: int) -> bool:
    """Whether the owner may still be running. Another host's process cannot
    be checked, so it counts as alive: its folder is ignored, not removed."""
    if owner_host != host():
        return True
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return True
    # A killed child its parent has not reaped yet still answers kill(0).
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rpartition(")")[2].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _siblings(parent: Path, target: str | None = None) -> Iterator[Tagged]:
    try:
        entries = list(parent.iterdir())
    except OSError:
        return
    for entry in entries:
        tagged = parse_sibling(entry)
        if tagged is not None and (target is None or tagged.target == target) and entry.is_dir():
            yield tagged


def remove_tree(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


def is_result_folder(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a folder that looks like granrs output."""
    root = Path(path)
    return root.is_dir() and any((root / marker).exists() for marker in RESULT_MARKERS)


def is_empty_dir(path: Path) -> bool:
    try:
        return not any(path.iterdir())
    except OSError:
        return False


def clean_leftovers(
    parent: str | os.PathLike[str], target: str | None = None, *, keep_checkpoints: bool = True
) -> list[Path]:
    """Remove what dead runs left next to the folders in ``parent`` (only
    those of ``target`` when given): partial folders (kept if they hold a
    checkpoint and ``keep_checkpoints``), and set-aside old results - put
    back when their folder is missing, else removed. Returns what was
    removed or restored."""
    root = Path(parent)
    touched: list[Path] = []
    for tagged in list(_siblings(root, target)):
        if alive(tagged.host, tagged.pid):
            continue
        if tagged.kind == "aside":
            home = root / tagged.target
            if not home.exists():
                try:
                    os.rename(tagged.path, home)
                    touched.append(home)
                    continue
                except OSError:
                    pass
            remove_tree(tagged.path)
            touched.append(tagged.path)
        elif not (keep_checkpoints and has_checkpoint(tagged.path)):
            remove_tree(tagged.path)
            touched.append(tagged.path)
    return touched


@dataclass(frozen=True)
class PartialFolder:
    """A partial folder of a run that did not commit (see
    :func:`partial_folders`)."""

    path: Path
    target: Path
    alive: bool
    has_checkpoint: bool
    mtime: float


def partial_folders(target: str | os.PathLike[str]) -> list[PartialFolder]:
    """The partial folders of result folder ``target``, newest first."""
    dest = Path(os.path.abspath(target))
    found = []
    for tagged in _siblings(dest.parent, dest.name):
        if tagged.kind != "partial":
            continue
        try:
            mtime = tagged.path.stat().st_mtime
        except OSError:
            continue
        found.append(
            PartialFolder(tagged.path, dest, alive(tagged.host, tagged.pid), has_checkpoint(tagged.path), mtime)
        )
    return sorted(found, key=lambda p: p.mtime, reverse=True)
