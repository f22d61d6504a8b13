"""Worker processes for simulations: libsumo holds one simulation per process.

Each task runs in a process of its own, at most one per core, so a simulation never shares
a process, its memory peak or its libsumo state with another. The processes are forked from
multiprocessing's fork server, a process that has imported the first tasks' modules and
run nothing else (spawned where there is no fork server): a worker does not pay again the
second of importing pandas, pyarrow and matplotlib that a spawned one did, which was most of
a short run's or a report's time. The server's socket (Python 3.11 binds one in a ``pymp-*``
folder, which a SIGKILL leaves behind) is in a folder of liftbench's in the user's cache,
not the system's temporary folder (``_server_folder``).
Unlike ``multiprocessing.Pool``, whose caller waits forever for a task whose worker died,
a worker that dies (a crash, the OOM killer) is an error naming its task. Workers ignore
Ctrl-C (the parent ends them, so a Ctrl-C prints one line, not one traceback per worker)
and end themselves when their parent dies, even by SIGKILL, instead of simulating on for
nobody. A task's exception comes back as it was raised when it can be pickled, else
(libsumo's carry SWIG objects) as a ModelRunError with its type and message.

Each worker has its own pipe to the parent, written from the worker's own thread. A
``multiprocessing.Queue`` would add a feeder thread to every worker, and in a pure-Python
simulation that thread's GIL hand-offs at each progress message cost LIFT 40 % of its run
time on a 10x10 grid. The parent waits on the pipes and sees a dead worker as the end of
its pipe.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from multiprocessing.connection import wait
from typing import Any, Callable, Hashable

from . import staging
from .errors import ModelRunError

CONTEXT = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
SOCKET_PATH_MAX = 100  # bytes: a Unix socket's path (108 with the terminating NUL on Linux)
PARENT_CHECK_S = 0.5

_channel = None  # in a worker: the pipe to the parent, for ``report``
_server_folder_set = False  # this process has chosen the fork server's temporary folder


def report(value: Any) -> None:
    """From inside a task: send ``value`` to the parent's ``on_message`` (a no-op outside)."""
    if _channel is not None:
        _channel.send(("message", value))


def watch_parent(parent: int) -> None:
    """End this process when ``parent`` is no longer its parent (it died)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)


def _portable(exc: BaseException) -> BaseException:
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return ModelRunError(f"{type(exc).__name__}: {exc}")


def _become_worker(parent: int) -> None:
    """Ignore Ctrl-C (the parent ends its workers) and end when ``parent`` dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=watch_parent, args=(parent,), name="parent-watch", daemon=True).start()


def _child(func, args, channel) -> None:
    global _channel
    _become_worker(os.getppid())  # the fork server, which ends with the process it serves
    _channel = channel
    try:
        channel.send(("done", func(*args)))
    except BaseException as exc:  # noqa: BLE001 - everything goes back to the parent
        channel.send(("error", _portable(exc)))


def run_tasks(tasks: dict[Hashable, tuple[Callable, tuple]], on_message: Callable | None = None,
              limit: int | None = None, keep_going: bool = False) -> dict:
    """Run ``func(*args)`` of every task, each in a fresh process, at most ``limit`` (the
    cores) at once; return {key: result}. ``on_message(key, value)`` receives ``report``
    calls. The first failure is raised (remaining workers are ended), unless ``keep_going``:
    then a failed task's result is its exception (a worker that died: a ModelRunError) and
    the others run on. An interrupt always ends them all."""
    pending = list(tasks.items())
    limit = max(1, min(len(pending), limit or os.cpu_count() or 1))
    if CONTEXT.get_start_method() == "forkserver":  # where the server listens and what it imports, once
        _server_folder()
        CONTEXT.set_forkserver_preload(sorted({__name__, *(f.__module__ for f, _ in tasks.values())} - {"__main__"}))
    running: dict = {}  # pipe from the worker -> (key, process)
    results: dict = {}

    def failed(key, error: BaseException) -> None:
        if not keep_going:
            raise error
        results[key] = error

    try:
        while pending or running:
            while pending and len(running) < limit:
                key, (func, args) = pending.pop(0)
                reader, writer = CONTEXT.Pipe(duplex=False)
                process = CONTEXT.Process(target=_child, args=(func, args, writer), daemon=True)
                process.start()
                writer.close()  # the worker holds the only write end: its death ends the pipe
                running[reader] = (key, process)
            for reader in wait(list(running)):
                key, process = running[reader]
                try:
                    kind, value = reader.recv()
                except EOFError:
                    running.pop(reader)
                    reader.close()
                    failed(key, _died(key, process))
                    continue
                if kind == "message":
                    if on_message is not None:
                        on_message(key, value)
                    continue
                running.pop(reader)
                reader.close()
                process.join()
                if kind == "error":
                    failed(key, value)
                else:
                    results[key] = value
    finally:
        for _, process in running.values():
            if process.is_alive():
                process.terminate()
        for reader, (_, process) in running.items():
            process.join()
            reader.close()
    return results


def _server_folder() -> None:
    """Give multiprocessing, before its fork server starts, a temporary folder of
    liftbench's own: ``<cache>/liftbench/processes/s<pid>``, claimed by this process,
    removed when it exits, a killed process's by the next that starts a server. Where that
    path would make the server's socket path too long, or the cache cannot be written,
    multiprocessing keeps the system's."""
    global _server_folder_set
    from multiprocessing import util

    if _server_folder_set:
        return
    _server_folder_set = True
    parent = staging.cache_folder() / "processes"
    if len(os.fsencode(parent)) + len("/s4194304/pymp-12345678/listener-12345678") > SOCKET_PATH_MAX:
        return
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging.remove_stale(parent, "s*")
        folder = staging.make(parent, f"s{os.getpid()}")
    except OSError:  # a cache that cannot be written (or a folder of that name that is not a stale one)
        return
    util.Finalize(None, shutil.rmtree, args=(str(folder), True), exitpriority=-101)  # after multiprocessing's own
    default, tempfile.tempdir = tempfile.tempdir, str(folder)
    try:
        util.get_temp_dir()  # multiprocessing's own, now inside ``folder``, for this process's lifetime
    finally:
        tempfile.tempdir = default


def _died(key, process) -> ModelRunError:
    process.join()
    code = process.exitcode
    how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
    return ModelRunError(f"the worker process of {key} died ({how}) without a result")


def in_fresh_process(func, *args):
    """``func(*args)`` in a new worker process; its result (or its exception) comes back."""
    return run_tasks({func.__name__: (func, args)})[func.__name__]


def in_subprocess(func, *args, scratch: Path | None = None):
    """``func(*args)`` in a new interpreter started by ``subprocess``, for a caller that is
    itself a daemonic process (a Dask worker), which multiprocessing forbids to have
    children. The call and its result (or exception) travel as pickles in files, in a
    folder of ``scratch`` (owned by this process, so that whoever cleans up after a kill
    can tell it is stale; else the system's temporary folder), removed when it returns; the
    child ignores Ctrl-C and ends when its parent dies, and an interrupted caller ends it."""
    if scratch is not None:
        Path(scratch).mkdir(parents=True, exist_ok=True)
        tmp = staging.make(Path(scratch), f"task-{os.getpid()}-{time.monotonic_ns()}")
    else:
        tmp = Path(tempfile.mkdtemp(prefix="liftbench-task-"))
    try:
        job, result = tmp / "job.pickle", tmp / "result.pickle"
        job.write_bytes(pickle.dumps((func, args)))
        child = subprocess.Popen([sys.executable, "-m", __name__, str(job), str(result), str(os.getpid())],
                                 stdin=subprocess.DEVNULL)
        try:
            code = child.wait()
        except BaseException:
            child.kill()
            child.wait()
            raise
        if not result.is_file():
            how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
            raise ModelRunError(f"the worker process of {func.__name__} died ({how}) without a result")
        kind, value = pickle.loads(result.read_bytes())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if kind == "error":
        raise value
    return value


def _subprocess_main(job: str, result: str, parent: str) -> None:
    _become_worker(int(parent))
    func, args = pickle.loads(Path(job).read_bytes())
    try:
        outcome = ("done", func(*args))
    except BaseException as exc:  # noqa: BLE001 - everything goes back to the caller
        outcome = ("error", _portable(exc))
    tmp = Path(f"{result}.tmp")
    tmp.write_bytes(pickle.dumps(outcome))
    tmp.rename(result)


if __name__ == "__main__":
    _subprocess_main(*sys.argv[1:4])
