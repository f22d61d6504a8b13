"""Folders written under a temporary name and published by one rename, and the clean-up of
those left behind by a process that was killed.

A staging folder holds an owner record (``.owner``: the tool, host, pid, process start
time); a folder liftbench keeps for the user to read (a failed run's logs) holds a mark
(``.liftbench``). Nothing is ever removed that does not carry one of them: a folder of the
user's own, whatever its name, is not liftbench's. A process killed by SIGKILL runs no
clean-up of its own, so whoever next stages a folder beside it (or ``liftbench clean``)
removes every sibling whose owner is gone. On another host a folder is only called stale
after ``GRACE`` seconds untouched. Scans never follow a symbolic link.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import socket
import time
from contextlib import contextmanager
from fnmatch import fnmatchcase
from pathlib import Path

from .errors import UserError

try:
    import fcntl
except ImportError:  # not on Windows: there a folder in use is told by its owner record alone
    fcntl = None

OWNER = ".owner"
MARK = ".liftbench"
TOOL = "liftbench"
GRACE = 24 * 3600.0  # s: staging folders whose owner is on another host


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux), to tell a reused pid."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def cache_folder() -> Path:
    """liftbench's folder in the user's cache (``$XDG_CACHE_HOME``, else ``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "liftbench"


def owner_record() -> dict:
    """This process, as an owner record says it."""
    pid = os.getpid()
    return {"tool": TOOL, "host": socket.gethostname(), "pid": pid, "start": _start_time(pid)}


def claim(folder: Path) -> None:
    """Record this process as ``folder``'s owner."""
    (folder / OWNER).write_text(json.dumps(owner_record()))


def release(folder: Path) -> None:
    """Remove the owner record before ``folder`` is published."""
    (folder / OWNER).unlink(missing_ok=True)


def mark(folder: Path, what: str) -> None:
    """Mark ``folder`` as one liftbench made and keeps (``what``: a failed run, ...)."""
    (folder / MARK).write_text(json.dumps({"tool": TOOL, "what": what}) + "\n")


def is_marked(folder: Path) -> bool:
    return _record(folder / MARK) is not None


def _record(path: Path) -> dict | None:
    """The record in ``path`` if liftbench wrote it (an owner record of earlier versions has
    exactly host, pid and start), else None."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(data, dict):
        return None
    if data.get("tool") == TOOL or set(data) == {"host", "pid", "start"}:
        return data
    return None


def make(parent: Path, name: str) -> Path:
    """Create ``parent/name`` (FileExistsError if it exists: names are reserved by mkdir,
    atomically) and claim it."""
    folder = parent / name
    folder.mkdir()
    claim(folder)
    return folder


def is_ours(folder: Path) -> bool:
    """A real folder (no link) with liftbench's owner record."""
    return folder.is_dir() and not folder.is_symlink() and _record(folder / OWNER) is not None


def is_stale(folder: Path) -> bool:
    """True if ``folder`` is liftbench's staging folder and its owner process is gone (on
    another host: untouched for ``GRACE`` seconds). A folder without liftbench's owner
    record is never stale: it is not liftbench's to remove."""
    owner = _record(folder / OWNER) if not folder.is_symlink() else None
    if owner is None:
        return False
    try:
        host, pid, start = owner["host"], int(owner["pid"]), owner.get("start")
    except (KeyError, TypeError, ValueError):
        return False
    if host != socket.gethostname():
        return _untouched_for(folder, GRACE)
    return not alive(pid, start)


def alive(pid: int, start: str | None) -> bool:
    """Whether process ``pid`` (started at ``start``, if known) still runs on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    except (OverflowError, ValueError):
        return False
    return start is None or _start_time(pid) in (None, start)


def _untouched_for(folder: Path, seconds: float) -> bool:
    try:
        return time.time() - folder.stat().st_mtime > seconds
    except OSError:
        return False


def folders(parent: Path, pattern: str) -> list[Path]:
    """The real folders (no links) directly in ``parent`` whose name matches ``pattern``."""
    try:
        with os.scandir(parent) as entries:
            return sorted(Path(e.path) for e in entries
                          if e.is_dir(follow_symlinks=False) and fnmatchcase(e.name, pattern))
    except (FileNotFoundError, NotADirectoryError):
        return []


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


def remove_stale(parent: Path, pattern: str, dry_run: bool = False) -> list[Path]:
    """Remove liftbench's stale staging folders directly in ``parent`` whose name matches
    ``pattern`` (one level, no links followed); return them."""
    removed = []
    for folder in folders(parent, pattern):
        if is_stale(folder):
            if not dry_run:
                shutil.rmtree(folder, ignore_errors=True)
            if dry_run or not folder.exists():
                removed.append(folder)
    return removed


@contextmanager
def exclusive(lock: Path, what: str):
    """Hold ``lock`` (a file, made if missing) for this process while the block runs, with
    this process's owner record in it; a UserError naming the holder if another process
    holds it. The lock is the kernel's (flock), so a killed holder's lock is free at once;
    where flock cannot be had (a file system without it), an owner record whose process is
    gone (``is_stale``'s rule) is taken over."""
    lock = Path(lock)
    with open(lock, "a+") as fh:
        if not _try_lock(fh):
            raise UserError(f"{what} is in use by {_holder(lock)}: wait for it to end, or stop it")
        fh.seek(0)
        fh.truncate()
        fh.write(json.dumps(owner_record()))
        fh.flush()
        try:
            yield
        finally:
            fh.seek(0)
            fh.truncate()
            fh.flush()
            if fcntl is not None:
                fcntl.flock(fh, fcntl.LOCK_UN)


def free(lock: Path) -> bool:
    """Whether no process holds ``lock`` (``exclusive``) now (a lock never made is free)."""
    if not Path(lock).is_file():
        return not Path(lock).exists()
    try:
        with open(lock) as fh:
            if not _try_lock(fh):
                return False
            if fcntl is not None:
                fcntl.flock(fh, fcntl.LOCK_UN)
            return True
    except OSError:
        return False


def _try_lock(fh) -> bool:
    if fcntl is not None:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                return False
    holder = _record(Path(fh.name))  # no flock here: the owner record decides
    return holder is None or not alive(int(holder["pid"]), holder.get("start"))


def _holder(lock: Path, wait: float = 2.0) -> str:
    """Who holds ``lock``, from its owner record (which the holder writes just after it
    took the lock: wait for it a moment)."""
    deadline = time.monotonic() + wait
    while (holder := _record(lock)) is None and time.monotonic() < deadline:
        time.sleep(0.05)
    if holder is None:
        return "another process"
    return f"process {holder.get('pid')} on {holder.get('host')}"
