"""``liftbench sweep``: one scenario over many seeds and presets, each model run a Dask task.

A sweep folder ``<out>/<scenario>/sweeps/<sweep-id>/`` holds one ordinary run folder per
(seed, preset), named ``s<seed>-<preset>``, and ``sweep.json``: the plan and the state of
every task. Each (seed, preset) is built once (a task); each model run on it is a task that
starts its own interpreter (libsumo holds one simulation per process, and SUMO's runner
redirects the process's own output), so a Dask worker only waits for it; when all its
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

import dataclasses
import json
import logging
import os
import shutil
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from . import schema, staging, store, workers
from .config import MAX_HORIZON, MAX_SEED, OSM_SUFFIXES, SCENARIO_DIR
from .models import BASE_PERIOD, KNOWN_MODELS
from .schema import all_of, between, each, field, non_empty, non_negative
from .errors import ModelRunError, UserError
from .runner import RunRequest, analysed_files, check_models, check_out_root, write_series, make_request
from .runner import manifest as run_manifest
from .runner import run_one
from .scenarios import BuiltScenario, build
from .scenarios.common import BUILD_INFO

SWEEP_FILE = "sweep.json"
DONE = "done.json"
SWEEPS = store.SWEEPS
MAX_SEEDS = 1000
PRESET_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-")
TASK_STATES = ("pending", "done", "failed")
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def _distinct(values) -> str | None:
    return None if len(set(values)) == len(values) else "a value is listed twice"


def _preset_name(name: str) -> str | None:
    return None if name and (set(name) <= PRESET_NAME_CHARS or Path(name).suffix in (".yaml", ".yml")) else \
        "must be a preset name or a preset file"


def _horizon(value: float) -> str | None:
    if not 0 < value <= MAX_HORIZON:
        return f"must be in (0, {MAX_HORIZON:g}] s"
    return None if value % BASE_PERIOD == 0 else f"must be a multiple of {BASE_PERIOD:g} s"


@dataclass(frozen=True, kw_only=True)
class _PlanFile:
    scenario: str = field(check=non_empty)
    scenario_sha256: str | None = field(None)
    seeds: list[int] = field(check=all_of(non_empty, lambda v: None if len(v) <= MAX_SEEDS else
                                          f"more than {MAX_SEEDS} seeds", each(between(0, MAX_SEED)), _distinct))
    presets: list[str] = field(check=all_of(non_empty, each(_preset_name), _distinct))
    models: list[str] = field(check=all_of(non_empty, each(lambda m: None if m in KNOWN_MODELS else
                                                           f"{m!r} is not a model"), _distinct))
    horizon: float | None = field(None, check=_horizon)


@dataclass(frozen=True, kw_only=True)
class _TaskState:
    state: str = field(check=lambda v: None if v in TASK_STATES else f"must be one of {', '.join(TASK_STATES)}")
    error: str | None = field(None)
    wall_time_s: float | None = field(None, check=non_negative)
    peak_rss_mib: float | None = field(None, check=non_negative)


@dataclass(frozen=True, kw_only=True)
class _SweepFile:
    plan: _PlanFile = field()
    tasks: dict[str, _TaskState] = field({})


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep runs: the scenario as given (name or file) and the sha256 of its file,
    seeds, presets, models and horizon (None: the scenario's)."""

    scenario: str
    scenario_sha256: str | None  # of the scenario's file when the sweep started
    seeds: tuple[int, ...]
    presets: tuple[str, ...]
    models: tuple[str, ...]
    horizon: float | None

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> "SweepPlan":
        return cls(data["scenario"], data["scenario_sha256"], tuple(data["seeds"]), tuple(data["presets"]),
                   tuple(data["models"]), data["horizon"])


def parse_seeds(text: str) -> tuple[int, ...]:
    """``1-20``, ``1,2,5`` or ``1-5,9``: distinct seeds in the order given."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise UserError(f"--seeds {text}: expected seeds like 1-20 or 1,3,7") from None
        if last < first:
            raise UserError(f"--seeds {text}: range {part.strip()} runs backwards")
        if last - first >= MAX_SEEDS:
            raise UserError(f"--seeds {text}: more than {MAX_SEEDS} seeds")
        seeds += range(first, last + 1)
    if len(set(seeds)) != len(seeds):
        raise UserError(f"--seeds {text}: a seed is listed twice")
    if len(seeds) > MAX_SEEDS:
        raise UserError(f"--seeds {text}: more than {MAX_SEEDS} seeds")
    outside = [seed for seed in seeds if not 0 <= seed <= MAX_SEED]
    if outside:
        raise UserError(f"--seeds {text}: seed {outside[0]} must be in [0, {MAX_SEED}]")
    return tuple(seeds)


def scenario_file(scenario: str) -> Path:
    """The file a scenario argument names (a built-in name: the package's YAML)."""
    if Path(scenario).suffix == ".sumocfg" or scenario.endswith(OSM_SUFFIXES):
        return Path(scenario)
    return schema.find_yaml(scenario, SCENARIO_DIR, "scenario")


def scenario_digest(scenario: str) -> str | None:
    """sha256 of the scenario's file (None if it is gone)."""
    try:
        return store.file_sha256(scenario_file(scenario))
    except (OSError, UserError):
        return None


def plan_for(scenario: str, seeds: tuple[int, ...], presets: tuple[str, ...], models: tuple[str, ...],
             horizon: float | None) -> SweepPlan:
    """A plan; a scenario given as a path is kept as an absolute one, so ``--resume`` works
    from any folder."""
    if Path(scenario).is_file():
        scenario = str(Path(scenario).resolve())
    return SweepPlan(scenario, scenario_digest(scenario), seeds, presets, models, horizon)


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


def read_plan(folder: Path) -> tuple[SweepPlan, dict]:
    """The plan and task states of a sweep folder, read through the same rules as the
    command line's options (a UserError naming the file and the key if anything is off)."""
    path = Path(folder) / SWEEP_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except FileNotFoundError:
        raise UserError(f"{folder}: not a sweep folder (no {SWEEP_FILE})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not a valid sweep file: {exc}") from None
    checked = schema.build(_SweepFile, data, str(path))
    p = checked.plan
    plan = SweepPlan(p.scenario, p.scenario_sha256, tuple(p.seeds), tuple(p.presets), tuple(p.models), p.horizon)
    return plan, {key: {k: v for k, v in dataclasses.asdict(state).items() if v is not None}
                  for key, state in checked.tasks.items()}


def _no_constant(constant: str):
    raise ValueError(f"{constant} is not JSON")


def write_state(folder: Path, plan: SweepPlan, tasks: dict) -> None:
    staging.write_text(Path(folder) / SWEEP_FILE,
                       json.dumps({"plan": plan.to_json(), "tasks": tasks}, indent=2, sort_keys=True) + "\n")


def check_resumable(plan: SweepPlan) -> None:
    """A resumed sweep must run what it started with: the scenario file unchanged."""
    if scenario_digest(plan.scenario) != plan.scenario_sha256:
        raise UserError(f"{plan.scenario}: changed (or gone) since the sweep started; start a new sweep")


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
    """Run one model of the pair in a fresh interpreter; its folder is published with
    ``done.json`` (its wall time and memory) only once the run is complete."""
    final = pair.partial / model
    if (final / DONE).is_file():
        return json.loads((final / DONE).read_text())
    staging.remove_stale(pair.partial, f".{model}.*{store.PARTIAL}")
    if final.exists():  # a run folder without done.json: an old crash's
        shutil.rmtree(final)
    tmp = staging.make(pair.partial, f".{model}.{os.getpid()}-{time.monotonic_ns()}{store.PARTIAL}")
    try:
        r = pair.request
        stats = workers.in_subprocess(run_one, model, built, r.params, r.horizon, tmp,
                                      scratch=pair.partial.parent / store.TASKS)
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

    settings = {"distributed.scheduler.allowed-failures": 1, "logging.distributed": "error"}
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
