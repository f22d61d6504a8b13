"""``liftbench sweep``: one scenario over many seeds and presets, each model run a Dask task.

A sweep folder ``<out>/<scenario>/sweeps/<sweep-id>/`` holds one ordinary run folder per
(seed, preset), named ``s<seed>-<preset>``, and ``sweep.json``: the plan and the state of
every task. Each (seed, preset) is built once (a task); each model run on it is a task that
runs in a process of its own (libsumo holds one simulation per process, and SUMO's runner
redirects the process's own output): forked from the Dask worker's fork server on the
sweep's own LocalCluster (whose workers are not daemonic), a new interpreter on a user's
cluster (whose may be), so a Dask worker only waits for it; when all its
models are done, a last task writes the pair's ``edges.csv`` and manifest and publishes the
folder. Until then it is ``.s<seed>-<preset>.partial``, and every model run inside it
appears complete (with ``done.json``) or not at all.

Resuming (``--resume``) reads the plan back and submits only what is missing: a published
pair is done, and so is a model run with its ``done.json``. A failed task is recorded with
its error and stops nothing else. Without a scheduler address the sweep starts a
``LocalCluster`` of single-threaded worker processes, one per core; with one, it uses that
cluster (whose workers must see the same file system). Only this module knows Dask.
"""

from __future__ import annotations

import json
import logging
import multiprocessing as mp
import os
import shutil
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from . import staging, store, workers
from .errors import ModelRunError, UserError
from .runner import RunRequest, analysed_files, check_models, check_out_root, write_series, make_request
from .runner import manifest as run_manifest
from .runner import run_one
from .scenarios import BuiltScenario, build
from .scenarios.common import BUILD_INFO
from .sweep_plan import PRESET_NAME_CHARS, SweepPlan, check_resumable, read_plan, write_state

DONE = "done.json"
SWEEPS = store.SWEEPS
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


@dataclass(frozen=True)
class Pair:
    """One (seed, preset) of a sweep: its request and where its run folder goes."""

    request: RunRequest
    name: str  # s<seed>-<preset>
    final: Path
    partial: Path


def pairs(plan: SweepPlan, folder: Path) -> list[Pair]:
    """Every (seed, preset) of the plan, validated as ``liftbench run`` would (a bad seed or
    preset is the user's error, before anything runs)."""
    out = []
    for preset in plan.presets:
        for seed in plan.seeds:
            request = make_request(plan.scenario, list(plan.models), plan.horizon, seed, preset, folder)
            if not set(request.preset) <= PRESET_NAME_CHARS:
                raise UserError(f"--params: preset name {request.preset!r} cannot name a folder")
            name = f"s{seed}-{request.preset}"
            out.append(Pair(request, name, folder / name, folder / f".{name}{store.PARTIAL}"))
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        raise UserError("--params: two presets have the same name")
    return out


def new_sweep(plan: SweepPlan, out_root: Path) -> Path:
    """Create the sweep folder (reserved by mkdir) with its plan; return it."""
    check_out_root(out_root)
    name = make_request(plan.scenario, list(plan.models), plan.horizon, plan.seeds[0], plan.presets[0],
                        out_root).scenario.name
    parent = store.confined(out_root, name, SWEEPS)
    parent.mkdir(parents=True, exist_ok=True)
    stem = store.timestamp()
    for suffix in range(1000):
        folder = parent / (stem if suffix == 0 else f"{stem}-{suffix}")
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        write_state(folder, plan, {})
        return folder
    raise ModelRunError(f"{parent}: no free sweep id for {stem}")


# --- tasks: run on Dask workers; arguments and results are plain, picklable values --------


def build_pair(pair: Pair) -> BuiltScenario:
    """Build the pair's scenario into its partial folder, unless a resumed sweep built it."""
    pair.partial.mkdir(parents=True, exist_ok=True)
    folder = pair.partial / "scenario"
    sc = pair.request.scenario
    if (folder / BUILD_INFO).is_file():  # builds are published whole: it is complete
        return BuiltScenario(sc.name, folder, sc.horizon, sc.seed, sc.signals_at_route_ends)
    built = build(sc, folder)
    check_models(built, pair.request)
    return built


def run_model(pair: Pair, built: BuiltScenario, model: str) -> dict:
    """Run one model of the pair in a fresh process (forked from the worker's fork server
    where the worker may have children, as the sweep's own local workers may, else a new
    interpreter); its folder is published with ``done.json`` (its wall time and memory) only
    once the run is complete."""
    final = pair.partial / model
    if (final / DONE).is_file():
        return json.loads((final / DONE).read_text())
    staging.remove_stale(pair.partial, f".{model}.*{store.PARTIAL}")
    if final.exists():  # a run folder without done.json: an old crash's
        shutil.rmtree(final)
    tmp = staging.make(pair.partial, f".{model}.{os.getpid()}-{time.monotonic_ns()}{store.PARTIAL}")
    try:
        r = pair.request
        if mp.current_process().daemon:  # a worker of the user's cluster: multiprocessing forbids it children
            stats = workers.in_subprocess(run_one, model, built, r.params, r.horizon, tmp,
                                          scratch=pair.partial.parent / store.TASKS)
        else:  # the sweep's own LocalCluster: forked from the worker's fork server
            stats = workers.in_fresh_process(run_one, model, built, r.params, r.horizon, tmp)
    except BaseException as exc:
        failed = store.keep_failed(tmp, pair.partial, model)
        if isinstance(exc, (UserError, ModelRunError)):
            raise ModelRunError(f"{pair.name}/{model}: {exc} (logs kept in {failed})") from None
        raise
    (tmp / DONE).write_text(json.dumps(stats, sort_keys=True) + "\n")
    staging.release(tmp)
    try:
        tmp.rename(final)
    except OSError:  # a twin of this task (a worker lost and rescheduled) published first
        shutil.rmtree(tmp, ignore_errors=True)
    return stats


def finish_pair(pair: Pair, built: BuiltScenario, stats: list[dict]) -> str:
    """Write the pair's edge table and manifest, as ``liftbench run`` does, and publish it."""
    r = pair.request
    folder = pair.partial
    write_series(built, r.models, folder, r.horizon)
    record = run_manifest(r, built, pair.name, folder, dict(zip(r.models, stats)))
    record["checksums"] = store.checksums(folder, analysed_files(r.models))
    store.write_manifest(folder, record)
    folder.rename(pair.final)
    return pair.name


# --- the client -------------------------------------------------------------------------


@dataclass
class Outcome:
    folder: Path
    done: int
    failed: dict  # task -> error
    skipped: int  # tasks a previous run of the sweep had completed
    wall_time_s: float
    warning: str | None = None  # why sweeps/latest was left alone


def execute(folder: Path, scheduler: str | None, n_workers: int | None, on_progress=None) -> Outcome:
    """Run every task of the sweep in ``folder`` not done yet, holding the folder's lock (a
    second sweep on it is refused, naming the process that runs it; a killed one's lock is
    free). Its scratch (Dask's, and each task's) lives in the folder, and what a killed
    sweep left of it is removed first, and at the end. ``on_progress(done, running, failed,
    total)`` as tasks finish."""
    folder = Path(folder)
    with staging.exclusive(folder / store.SWEEP_LOCK, f"sweep {folder}"):
        _clear_scratch(folder)
        try:
            return _execute(folder, scheduler, n_workers, on_progress)
        finally:
            _clear_scratch(folder)


def _clear_scratch(folder: Path) -> None:
    """Remove the sweep's Dask scratch (the lock is ours: no cluster of another sweep uses
    it) and the scratch folders of task processes that are gone."""
    scratch = folder / store.DASK_SCRATCH
    if staging.is_marked(scratch) and not scratch.is_symlink():
        shutil.rmtree(scratch, ignore_errors=True)
    staging.remove_stale(folder / store.TASKS, "*")
    try:
        (folder / store.TASKS).rmdir()  # only if empty
    except OSError:
        pass


def _execute(folder: Path, scheduler: str | None, n_workers: int | None, on_progress=None) -> Outcome:
    from distributed import as_completed

    start = time.perf_counter()
    plan, _ = read_plan(folder)
    check_resumable(plan)
    todo = pairs(plan, Path(folder))
    states: dict[str, dict] = {}
    skipped = 0
    for pair in todo:
        for model in plan.models:
            key = f"{pair.name}/{model}"
            if (pair.final / store.MANIFEST).is_file() or (pair.partial / model / DONE).is_file():
                states[key] = {"state": "done"}
                skipped += 1
            else:
                states[key] = {"state": "pending"}
    write_state(folder, plan, states)
    total = len(states)
    failed: dict[str, str] = {}
    with _client(scheduler, n_workers, folder / store.DASK_SCRATCH) as client:
        prefix = f"{Path(folder).name}-{os.getpid()}"
        futures = {}
        for pair in todo:
            if (pair.final / store.MANIFEST).is_file():
                continue
            built = client.submit(build_pair, pair, key=f"{prefix}-build-{pair.name}", pure=False)
            runs = [client.submit(run_model, pair, built, m, key=f"{prefix}-run-{pair.name}/{m}", pure=False)
                    for m in plan.models]
            futures[built] = ("build", pair.name)
            futures.update({f: ("run", f"{pair.name}/{m}") for f, m in zip(runs, plan.models)})
            finish = client.submit(finish_pair, pair, built, runs, key=f"{prefix}-finish-{pair.name}", pure=False)
            futures[finish] = ("finish", pair.name)

        def report():
            if on_progress is not None:
                done = sum(s["state"] == "done" for s in states.values())
                on_progress(done, _running(client, prefix), len(failed), total)

        report()
        for future in as_completed(list(futures)):
            kind, key = futures[future]
            error = future.exception() if future.status == "error" else None
            if kind == "run":  # a failed build fails its runs with the build's error
                states[key] = {"state": "done", **future.result()} if error is None else \
                    {"state": "failed", "error": _message(error)}
                if error is not None:
                    failed[key] = states[key]["error"]
            elif kind == "finish" and error is not None:
                tasks = [f"{key}/{m}" for m in plan.models]
                if all(states[t]["state"] == "done" for t in tasks):  # the runs went well: it was the finish
                    for task in tasks:
                        states[task] = {"state": "failed", "error": f"writing the run folder: {_message(error)}"}
                        failed[task] = states[task]["error"]
            write_state(folder, plan, states)
            report()
    warning = store.point_latest(Path(folder)) if not failed else None  # sweeps/latest: the newest complete sweep
    done = sum(s["state"] == "done" for s in states.values())
    return Outcome(Path(folder), done - skipped, failed, skipped, time.perf_counter() - start, warning)


def _message(error: BaseException) -> str:
    text = str(error)
    return text if isinstance(error, (ModelRunError, UserError)) else f"{type(error).__name__}: {text}"


def _running(client, prefix: str) -> int:
    try:
        processing = client.processing()
    except Exception:  # the scheduler is going away: the count is only for the display
        return 0
    return sum(1 for keys in processing.values() for k in keys if str(k).startswith(f"{prefix}-run-"))


def check_scheduler(scheduler: str) -> None:
    """Refuse a scheduler address that is not one, or that cannot be reached (before a
    sweep folder exists)."""
    check_address(scheduler)
    with _client(scheduler, None):
        pass


def check_address(scheduler: str) -> None:
    """A Dask scheduler address, ``scheme://host:port`` (or ``host:port``, tcp), checked
    before anything connects to it."""
    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, location = parse_address(scheduler)
        if scheme not in SCHEDULER_SCHEMES:
            raise ValueError(f"unknown scheme {scheme!r} (use {', '.join(SCHEDULER_SCHEMES)})")
        if scheme != "inproc":
            host, port = parse_host_port(location)
            if not host or port is None or not 0 < int(port) < 65536:
                raise ValueError("expected host:port")
    except (ValueError, TypeError) as exc:
        raise UserError(f"--scheduler {scheduler}: not a scheduler address ({exc}); e.g. tcp://host:8786") from None


@contextmanager
def _client(scheduler: str | None, n_workers: int | None, scratch: Path | None = None):
    """A Dask client: of the cluster at ``scheduler``, else of a LocalCluster with one
    single-threaded worker process per core (``n_workers``), which ends with the sweep, its
    scratch space in ``scratch`` and its workers quiet (``dask_setup``)."""
    import dask
    from distributed import Client, LocalCluster

    settings = {"distributed.scheduler.allowed-failures": 1, "logging.distributed": "error",
                # the local workers may have children: each model run is forked from the worker's
                # fork server, not a new interpreter importing pandas, pyarrow and libsumo again
                "distributed.worker.daemon": False}
    if scratch is not None and not scheduler:  # the scheduler's scratch too, not the system's temporary folder
        scratch.mkdir(exist_ok=True)
        staging.mark(scratch, "a sweep's Dask scratch space")
        settings["temporary-directory"] = str(scratch)
    with dask.config.set(settings):
        if scheduler:
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
            with client:
                yield client
            return
        n = n_workers or os.cpu_count() or 1
        options = {} if scratch is None else {"local_directory": str(scratch)}
        # the scheduler's HTTP server on a free port: with None it still takes 8787, and a second
        # sweep on the machine printed Dask's "Port 8787 is already in use" warning
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=logging.CRITICAL, preload=[__name__], **options) as cluster:
            with Client(cluster) as client:
                client.run(_end_with, os.getpid())
                yield client


def dask_setup(worker) -> None:
    """Dask's preload hook, run in each worker process of the local cluster: a session of
    its own, so that a Ctrl-C at the terminal reaches only the sweep (which ends the
    cluster), and its output (logging, tracebacks) to nowhere: the sweep reports."""
    os.setsid()
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: its own session keeps the terminal's Ctrl-C away
        pass
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.close(null)


def _end_with(parent: int) -> None:
    """Run on each worker of a LocalCluster: it ends when the sweep's process is gone
    (killed, even by SIGKILL), as ``workers`` does for its own processes."""
    threading.Thread(target=workers.watch_parent, args=(parent,), daemon=True, name="liftbench-parent-watch").start()
