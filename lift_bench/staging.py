"""Folders written under a temporary name and published by one rename, and the clean-up of
those left behind by a process that was killed.

A staging folder holds an owner record (host, pid, process start time). A process killed
by SIGKILL runs no clean-up of its own, so whoever next stages a folder beside it (or
``liftbench clean``) removes every sibling whose owner is gone. On another host, or with
no owner record, a folder is only called stale after ``GRACE`` seconds untouched.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
from contextlib import contextmanager
from pathlib import Path

OWNER = ".owner"
GRACE = 24 * 3600.0  # s: staging folders whose owner cannot be checked


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux), to tell a reused pid."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def claim(folder: Path) -> None:
    """Record this process as ``folder``'s owner."""
    pid = os.getpid()
    (folder / OWNER).write_text(json.dumps({"host": socket.gethostname(), "pid": pid, "start": _start_time(pid)}))


def release(folder: Path) -> None:
    """Remove the owner record before ``folder`` is published."""
    (folder / OWNER).unlink(missing_ok=True)


def make(parent: Path, name: str) -> Path:
    """Create ``parent/name`` (FileExistsError if it exists: names are reserved by mkdir,
    atomically) and claim it."""
    folder = parent / name
    folder.mkdir()
    claim(folder)
    return folder


def is_stale(folder: Path) -> bool:
    """True if ``folder``'s owner process is gone (or, where that cannot be checked, the
    folder was untouched for ``GRACE`` seconds)."""
    try:
        owner = json.loads((folder / OWNER).read_text())
        host, pid, start = owner["host"], int(owner["pid"]), owner.get("start")
    except (OSError, ValueError, KeyError, TypeError):
        return _untouched_for(folder, GRACE)
    if host != socket.gethostname():
        return _untouched_for(folder, GRACE)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return start is not None and _start_time(pid) not in (None, start)


def _untouched_for(folder: Path, seconds: float) -> bool:
    try:
        return time.time() - folder.stat().st_mtime > seconds
    except OSError:
        return False


@contextmanager
def replacing(folder: Path):
    """Yield a hidden sibling of ``folder`` to write its new content into; on success it
    replaces ``folder`` as a whole, on failure (an interrupt too) it is removed. Siblings
    that killed writers left are removed first."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(folder.parent, f".{folder.name}.*.building")
    tmp = make(folder.parent, f".{folder.name}.{os.getpid()}-{time.monotonic_ns()}.building")
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    release(tmp)
    if folder.exists():
        shutil.rmtree(folder)
    tmp.rename(folder)


def write_text(path: Path, text: str) -> None:
    """Write a file so that it is never seen half-written: a temporary name, then a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def remove_stale(parent: Path, pattern: str) -> list[Path]:
    """Remove the stale folders in ``parent`` matching ``pattern``; return them."""
    removed = []
    for folder in sorted(Path(parent).glob(pattern)):
        if folder.is_dir() and not folder.is_symlink() and is_stale(folder):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed
