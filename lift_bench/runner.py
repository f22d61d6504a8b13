"""``liftbench run``: check everything, build the scenario once, run every model on it in
worker processes, store.

Every check a user's input can fail (scenario, preset, options, each model's own
``check``) runs before the first model starts. Each model runs in a fresh process of its own
(``workers``; libsumo holds one simulation per process), at most one per core, and reports its
simulated time for the progress bars.
"""

from __future__ import annotations

import dataclasses
import gc
import platform
import resource
import subprocess
import time
from importlib import metadata
from pathlib import Path

from . import __version__, edge_table, edgedata, measures, standstills, store, workers
from .config import PACKAGE_ROOT, Scenario, with_overrides
from .presets import UXSIM_CORES, ModelParams, load_preset
from .errors import ModelRunError, UserError
from .models import (BASE_PERIOD, DEFAULT_MODELS, EDGEDATA, KNOWN_MODELS, MODELS, PEER_EXTRA, TRIPINFO, check,
                     describe, runner)
from .models import stays
from .models.sumo_run import console_to
from .progress import RunDisplay
from .standstills import STANDSTILLS
from .scenarios import BuiltScenario, build, load_scenario
from .scenarios.common import read_build_info


@dataclasses.dataclass(frozen=True)
class RunRequest:
    scenario: Scenario
    preset: str
    params: ModelParams
    models: tuple[str, ...]
    horizon: float
    out_root: Path
    trajectories: bool = False  # micro writes FCD (``models.FCD``)
    xml: bool = False  # every model writes SUMO's edgedata.xml beside its Parquet


def make_request(
    scenario: str, models: list[str] | None, horizon: float | None, seed: int | None,
    preset: str, out_root: Path, sigma: float | None = None, trajectories: bool = False,
    uxsim_core: str | None = None, xml: bool = False,
) -> RunRequest:
    """Validate the user's choices into a RunRequest (UserError on anything wrong)."""
    if horizon is not None and not (horizon > 0 and horizon % BASE_PERIOD == 0):  # nan and inf too
        raise UserError(f"--horizon {horizon:.15g}: must be a positive multiple of {BASE_PERIOD:g} s")
    check_out_root(Path(out_root))
    sc = with_overrides(load_scenario(scenario, horizon), seed, horizon)
    if sc.horizon % BASE_PERIOD:
        raise UserError(f"{sc.source}: horizon: {sc.horizon:g} s is not a multiple of {BASE_PERIOD:g} s")
    chosen = tuple(models) if models else DEFAULT_MODELS
    unknown = [m for m in chosen if m not in KNOWN_MODELS]
    if unknown:
        raise UserError(f"--models: unknown model {unknown[0]!r} (choose from {', '.join(MODELS)})")
    missing = [m for m in chosen if m not in MODELS]
    if missing:
        raise UserError(f"--models: {missing[0]} is a peer model that is not installed; install it with: {PEER_EXTRA}")
    if len(set(chosen)) != len(chosen):
        raise UserError("--models: a model is named twice")
    p = load_preset(preset, sc.name, sc.kind)
    params = p.for_scenario(sc.name, sc.kind)
    if sigma is not None:
        if not 0 <= sigma <= 1:
            raise UserError(f"--sigma {sigma:.15g}: must be in [0, 1]")
        params = dataclasses.replace(params, micro=dataclasses.replace(params.micro, sigma=sigma))
    if uxsim_core is not None:
        if uxsim_core not in UXSIM_CORES:
            raise UserError(f"--uxsim-core {uxsim_core}: must be one of {', '.join(UXSIM_CORES)}")
        params = dataclasses.replace(params, uxsim=dataclasses.replace(params.uxsim, core=uxsim_core))
    return RunRequest(sc, p.name, params, chosen, sc.horizon, Path(out_root), trajectories, xml)


def check_out_root(root: Path) -> None:
    """SUMO splits its file-list options at commas, so no path it is given may hold one."""
    if "," in str(root.resolve()):
        raise UserError(f"--out {root}: SUMO cannot use a path with a comma ({root.resolve()})")


@dataclasses.dataclass(frozen=True)
class RunOutcome:
    folder: Path  # the published run folder
    failed: dict[str, str]  # model -> its one-line error (its logs are in ``<model>.failed/``)
    warning: str | None = None  # why ``latest`` was left alone (not liftbench's)


FAILED_SUFFIX = ".failed"  # a failed model's folder in a published run: <model>.failed/


def execute(request: RunRequest, show_progress: bool = True) -> RunOutcome:
    """Run the request and publish the models that ran. One model's failure is that
    model's only: refused by its own check, crashed or failed mid-run, it is recorded in
    the manifest with its error, its logs are kept in ``<model>.failed/``, and the others
    are published as a normal run. Only if no model can run is the run not published: a
    UserError if every check refused (nothing ran), a ModelRunError (logs kept) else."""
    sc = request.scenario
    run_id = store.new_run_id(sc.seed)
    with store.staged_run(request.out_root, sc.name, run_id) as run:
        built = build(sc, run.staging / "scenario")
        failed = refused_models(built, request)
        runnable = tuple(m for m in request.models if m not in failed)
        if not runnable:
            raise UserError("no model can run on this scenario: " + "; ".join(failed.values()))
        stats, crashed = run_models(built, dataclasses.replace(request, models=runnable), run.staging, show_progress)
        failed.update(crashed)
        ran = tuple(m for m in runnable if m not in failed)
        if not ran:
            raise ModelRunError("every model failed: " + "; ".join(failed[m] for m in request.models))
        for model in failed:
            keep_model_logs(run.staging, model, failed[model])
        write_series(built, ran, run.staging, request.horizon)
        record = manifest(request, built, run.final.name, run.staging, stats, ran, failed)
        record["checksums"] = store.checksums(run.staging, analysed_files(ran))
        store.write_manifest(run.staging, record)
    return RunOutcome(run.final, {m: failed[m] for m in request.models if m in failed}, run.warning)


def analysed_files(models) -> list[str]:
    """The files of a run that compare, fd and report read (besides the manifest)."""
    return [*(edge_table.part(m) for m in models), store.DEPARTURES, *(f"{m}/{TRIPINFO}" for m in models)]


def check_models(built: BuiltScenario, request: RunRequest) -> None:
    """Every model's input check, before any model runs, where every model must run (a
    sweep's pair, a bench): the first refusal is a UserError."""
    refused = refused_models(built, request)
    if refused:
        raise UserError(next(iter(refused.values())))


def refused_models(built: BuiltScenario, request: RunRequest) -> dict[str, str]:
    """Every model's input check, before any model runs: model -> why it cannot run (its
    check refused the input, or failed itself), for those that cannot."""
    refused = {}
    for model in request.models:
        try:
            check(model, built, request.params)
        except UserError as exc:
            refused[model] = f"model {model}: refused by its input check: {exc}"
        except Exception as exc:  # noqa: BLE001 - a check that breaks fails its own model only
            refused[model] = f"model {model}: its input check failed: {type(exc).__name__}: {exc}"
    return refused


def keep_model_logs(folder: Path, model: str, error: str) -> Path:
    """A failed model's folder (whatever it wrote, its logs) as ``<model>.failed/`` with
    ``error.log``; its name tells no reader to take its partial outputs for results."""
    kept = folder / f"{model}{FAILED_SUFFIX}"
    (folder / model).mkdir(parents=True, exist_ok=True)
    (folder / model / store.ERROR_LOG).write_text(error + "\n")
    (folder / model).rename(kept)
    return kept


def write_series(built: BuiltScenario, models: tuple[str, ...], folder: Path, horizon: float) -> list[str]:
    """Each model's edge series from its edgeData into the run's edge table, one model at a
    time (``edge_table``); the files written."""
    geometry = measures.edge_geometry(built.net)
    return [edge_table.write_model(measures.edge_series(edgedata.read(folder / m / EDGEDATA), geometry, m,
                                                        BASE_PERIOD, horizon), folder, m)
            for m in models]


def run_models(built: BuiltScenario, request: RunRequest, folder: Path, show_progress: bool) -> tuple[dict, dict]:
    """Run every requested model in parallel worker processes: (per-model stats of those
    that ran, model -> one-line error of those that failed)."""
    tasks = {m: (run_one, (m, built, request.params, request.horizon, folder / m, request.trajectories, request.xml))
             for m in request.models}
    with RunDisplay(request.models, request.horizon, show_progress) as display:
        results = workers.run_tasks(tasks, display.update, keep_going=True)
    stats = {m: r for m, r in results.items() if not isinstance(r, BaseException)}
    failed = {m: _failure_line(m, r) for m, r in results.items() if isinstance(r, BaseException)}
    return stats, failed


def _failure_line(model: str, error: BaseException) -> str:
    text = str(error)
    if isinstance(error, UserError | ModelRunError):
        return text if text.startswith(f"model {model}") else f"model {model}: {text}"
    return f"model {model} failed: {type(error).__name__}: {text}"


def run_one(model: str, built: BuiltScenario, params: ModelParams, horizon: float, out: Path,
            trajectories: bool = False, xml: bool = False) -> dict:
    """Worker body: run one model, console output to ``console.log``; return wall time and
    memory. The cyclic garbage collector is off: the engines make no reference cycles, but
    their millions of small records made it rescan the heap again and again (1.5 of 5 s of
    LIFT on a 10x10 grid), and the process ends with the task. A failure comes back as one line: the model, the error, and SUMO's own last
    error message (from ``sumo.log`` or the console), which the exception alone lacks."""
    try:
        with console_to(out / "console.log"):
            gc.disable()  # see below
            _reset_peak_rss()
            start = time.perf_counter()
            runner(model, trajectories)(built, params, horizon, out, workers.report, xml)
            wall = time.perf_counter() - start
            measured = {"wall_time_s": round(wall, 3), "peak_rss_mib": round(_peak_rss_kib() / 1024, 1)}
            stays.store(out)  # the store's work, not the model's: after its time and memory
    except UserError as exc:
        raise UserError(f"model {model}: {exc}") from None
    except Exception as exc:
        cause = sumo_error(out)
        raise ModelRunError(f"model {model} failed: {type(exc).__name__}: {exc}"
                            + (f"; SUMO: {cause}" if cause else "")) from None
    return measured


def _reset_peak_rss() -> None:
    """Start the process's peak-memory mark afresh (Linux): a worker is forked (from the
    fork server, or before a spawn execs), and the kernel's mark keeps the parent's size at
    the fork, so a parent that had read a large network made a small model look as large
    as itself."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _peak_rss_kib() -> int:
    """The process's peak resident memory (KiB) since ``_reset_peak_rss``: VmHWM, else
    getrusage's (which counts from the fork)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def sumo_error(folder: Path) -> str | None:
    """SUMO's last ``Error:`` line in a model folder's ``sumo.log`` or ``console.log``."""
    for name in ("sumo.log", "console.log"):
        try:
            lines = (folder / name).read_text(errors="replace").splitlines()
        except OSError:
            continue
        errors = [line.strip() for line in lines if line.lstrip().startswith("Error:")]
        if errors:
            return errors[-1][:300]
    return None


def manifest(request: RunRequest, built: BuiltScenario, run_id: str, folder: Path, stats: dict, ran=None,
             failed: dict | None = None) -> dict:
    """``notes``: what a reader must know to read the results (vehicle types, what the
    models leave out or approximate on this network); ``vehicle_types`` with the one size
    lift and lwr use; ``models``: those that ran (``edges.csv`` holds them);
    ``failed_models``: model -> its error and the folder its logs are kept in; ``gridlock``:
    per SUMO model that deadlocked, where and since when (``standstills``), from the
    outputs in ``folder``."""
    sc = request.scenario
    mix = built.vehicle_mix
    ran = tuple(request.models if ran is None else ran)
    failed = failed or {}
    model_notes, model_facts = describe(ran, built, request.params)
    gridlock = {m: record for m in ran if (record := standstills.summary(standstills.read(folder / m / STANDSTILLS)))}
    return {
        "run_id": run_id,
        "scenario": sc.name,
        "kind": sc.kind,
        "scenario_source": sc.source,
        "vehicles": mix.vehicles,
        "vehicle_types": {t.id: {"length": t.length, "min_gap": t.min_gap, "vehicles": t.vehicles} for t in mix.types},
        "effective_length": round(mix.effective_length, 6),
        "notes": read_build_info(built.folder)["notes"] + model_notes
        + [standstills.note(m, record) for m, record in gridlock.items()],
        "gridlock": gridlock,
        "model_facts": model_facts,
        "seed": sc.seed,
        "horizon_s": request.horizon,
        "base_period_s": BASE_PERIOD,
        "preset": request.preset,
        "params": dataclasses.asdict(request.params),
        "models": list(ran),
        "failed_models": {m: {"error": failed[m], "logs": f"{m}{FAILED_SUFFIX}"} for m in request.models if m in failed},
        "trajectories": request.trajectories,
        "xml": request.xml,
        "observed_edges": list(sc.observed_edges),
        "reference": sc.reference,
        "model_stats": stats,
        "versions": versions(),
        "git_revision": git_revision(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def versions() -> dict:
    out = {"liftbench": __version__, "python": platform.python_version()}
    for dist in ("eclipse-sumo", "libsumo", "sumolib", "numpy", "pandas"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def git_revision() -> str | None:
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=PACKAGE_ROOT, capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=PACKAGE_ROOT, capture_output=True, text=True)
    except OSError:
        return None
    if rev.returncode != 0:
        return None
    return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
