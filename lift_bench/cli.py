"""The ``liftbench`` command line: parse options, delegate, turn bad input into exit code 2."""

from __future__ import annotations

import functools
import os
import signal
import time
import traceback
from pathlib import Path
from typing import List, Optional

import typer

from .errors import ModelRunError, UserError
from .models import MODELS

app = typer.Typer(
    help=(
        "Benchmark mesoscopic traffic models (SUMO MESO, SUMO meso-LTM, our LIFT) against SUMO's "
        "microscopic simulation and kinematic-wave theory, on the same vehicle departures."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is plain: "[default: ...]" is shown, not taken for markup
)

RESULTS = Path("results")


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: every ``finally`` and clean-up runs."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def _show_version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"liftbench {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(False, "--version", callback=_show_version, is_eager=True,
                                 help="Show the version and exit."),
) -> None:
    signal.signal(signal.SIGTERM, _on_sigterm)


def _comma_list(value: Optional[str]) -> Optional[List[str]]:
    if value is None:
        return None
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise UserError("expected a comma-separated list, got an empty one")
    return items


def user_errors(func):
    """One line on stderr for every way a command can end badly: a UserError, or a file
    that cannot be read or written, exit 2; a model crash exit 1; Ctrl-C or SIGTERM exit
    130 or 143; any other exception (a bug) exit 1, its traceback in a log file it names."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except typer.Exit:  # a command's own exit code
            raise
        except UserError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except ModelRunError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt as exc:
            terminated = isinstance(exc, _Terminated)
            typer.echo(f"{'terminated' if terminated else 'interrupted'}: stopped, nothing of it kept", err=True)
            raise typer.Exit(143 if terminated else 130) from None
        except OSError as exc:
            if exc.filename is None:
                _internal_error(exc)
            typer.echo(f"error: {exc.filename}: {exc.strerror}", err=True)
            raise typer.Exit(2) from None
        except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback kept
            _internal_error(exc)

    return wrapper


def _internal_error(exc: Exception):
    """A bug: one line, and its traceback kept in the user's cache folder (never the
    results, never the system's temporary folder)."""
    folder = cache_folder() / "errors"
    log = folder / f"error-{time.strftime('%Y%m%d-%H%M%S')}-{id(exc):x}.log"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        log.write_text(traceback.format_exc())
        where = f" (traceback in {log})"
    except OSError:
        where = ""
    typer.echo(f"error: internal error: {type(exc).__name__}: {exc}{where}", err=True)
    raise typer.Exit(1) from None


def cache_folder() -> Path:
    """liftbench's folder in the user's cache (``$XDG_CACHE_HOME``, else ``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "liftbench"


@app.command()
@user_errors
def build(
    scenario: str = typer.Argument(..., help="Built-in scenario (corridor, lanedrop, grid), a scenario YAML or a .sumocfg."),
    out: Optional[Path] = typer.Option(None, help="Output folder [default: ./scenarios/generated/<name>, from the "
                                                  "current folder, never inside the installed package]."),
    seed: Optional[int] = typer.Option(None, help="Override the scenario's seed [default: the scenario's]."),
    horizon: Optional[float] = typer.Option(None, help="Override the horizon (s): departures after it are cut [default: the scenario's]."),
):
    """Generate a scenario's SUMO files: plain XML, .net.xml (netconvert), routes, departures.csv."""
    from .config import load_scenario, with_overrides
    from .runner import check_out_root
    from .scenarios import build as build_scenario

    sc = with_overrides(load_scenario(scenario, horizon), seed, horizon)
    folder = out or Path("scenarios") / "generated" / sc.name
    check_out_root(folder)
    built = build_scenario(sc, folder)
    typer.echo(f"built {sc.name} (seed {sc.seed}) in {built.folder}")


@app.command()
@user_errors
def run(
    scenario: str = typer.Argument(..., help="Built-in scenario (corridor, lanedrop, grid), a scenario YAML or a .sumocfg."),
    models: Optional[str] = typer.Option(None, help=f"Comma-separated models [default: all installed: {','.join(MODELS)}]."),
    horizon: Optional[float] = typer.Option(None, help="Simulated seconds, a multiple of 60 [default: the scenario's]."),
    seed: Optional[int] = typer.Option(None, help="Departure seed [default: the scenario's]."),
    params: str = typer.Option("paper", help="Parameter preset name (configs/<name>.yaml) or path."),
    sigma: Optional[float] = typer.Option(None, help="Override micro driver imperfection (Krauss sigma, 0..1) [default: the preset's]."),
    out: Path = typer.Option(RESULTS, help="Results root: the run goes to <out>/<scenario>/<run-id>/."),
    trajectories: bool = typer.Option(False, help="Record micro's vehicle positions each second (fcd.xml, "
                                                  "large) for timespace --trajectories."),
    uxsim_core: Optional[str] = typer.Option(None, help="The uxsim model's core: python or cpp [default: the "
                                                        "preset's, python]."),
    xml: bool = typer.Option(False, help="Every model also writes SUMO's edgedata.xml beside its edgedata.parquet."),
    progress: bool = typer.Option(True, help="Show progress bars."),
):
    """Build a scenario and run every model on the same departures; store edge series."""
    from .runner import FAILED_SUFFIX, execute, make_request
    from .store import read_manifest

    request = make_request(scenario, _comma_list(models), horizon, seed, params, out, sigma, trajectories, uxsim_core,
                           xml)
    outcome = execute(request, show_progress=progress)
    for note in read_manifest(outcome.folder)["notes"]:
        typer.echo(f"note: {note}", err=True)
    if outcome.warning:
        typer.echo(f"warning: {outcome.warning}", err=True)
    if not outcome.failed:
        typer.echo(f"run complete: {outcome.folder}")
        return
    ran = len(request.models) - len(outcome.failed)
    typer.echo(f"run published with {ran} of {len(request.models)} models: {outcome.folder}")
    for model, error in outcome.failed.items():
        typer.echo(f"error: {error} (logs kept in {outcome.folder / (model + FAILED_SUFFIX)})", err=True)
    raise typer.Exit(1)


@app.command()
@user_errors
def bench(
    scenario: str = typer.Argument("corridor", help="Scenario name or YAML path."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models [default: all]."),
    horizon: Optional[float] = typer.Option(None, help="Simulated seconds, a multiple of 60 [default: the scenario's]."),
    params: str = typer.Option("paper", help="Parameter preset name or path."),
    repeat: int = typer.Option(3, min=1, max=100, help="Runs per model; the fastest counts."),
    sizes: Optional[str] = typer.Option(None, help="Grid scenarios: comma-separated sides to sweep, e.g. 5,10,15 "
                                                   "(demand scaled to keep the vehicle-link events per road edge) "
                                                   "[default: none: the scenario's own size, no sweep]."),
    vehicles: Optional[int] = typer.Option(None, help="Grid scenarios: vehicles at the scenario's own size "
                                                      "[default: its demand]."),
    out: Path = typer.Option(RESULTS, help="With --sizes: results root; the sweep goes to <out>/<scenario>/bench/."),
):
    """Time each model on a scenario, one at a time: wall time, peak memory, lift/meso-ltm
    ratio; with --sizes, a sweep of grid sizes written to bench.csv, with its log-log figure."""
    from .bench import benchmark, exponents, format_table, sweep, write_sweep
    from .runner import make_request

    request = make_request(scenario, _comma_list(models), horizon, None, params, out)
    if sizes is None and vehicles is None:
        typer.echo(format_table(benchmark(request, repeat), request.horizon))
        return
    try:
        sides = [int(s) for s in _comma_list(sizes)] if sizes else [None]
    except ValueError:
        raise UserError(f"--sizes {sizes}: expected comma-separated integers") from None
    benches = sweep(request, sides, vehicles, repeat)
    for b in benches:
        typer.echo(format_table(b, request.horizon) + "\n")
    folder = write_sweep(benches, Path(out) / request.scenario.name / "bench")
    for row in exponents(benches):
        typer.echo(f"cost exponent of {row['model']} in vehicle-link events: {row['cost_exponent']:.2f}")
    typer.echo(f"written: {folder}")


@app.command()
@user_errors
def sweep(
    scenario: Optional[str] = typer.Argument(None, help="Scenario name or YAML path (not with --resume)."),
    seeds: str = typer.Option("1-20", help="Seeds: a range and/or a comma-separated list, e.g. 1-20 or 1,4,9."),
    params: str = typer.Option("paper", help="Comma-separated parameter presets (names or paths)."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models [default: all]."),
    horizon: Optional[float] = typer.Option(None, help="Simulated seconds, a multiple of 60 [default: the scenario's]."),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address, e.g. tcp://host:8786 "
                                                      "[default: a local cluster]."),
    workers: Optional[int] = typer.Option(None, min=1, max=1024, help="Local cluster: worker processes "
                                                                      "[default: one per core]."),
    out: Path = typer.Option(RESULTS, help="Results root: the sweep goes to <out>/<scenario>/sweeps/<sweep-id>/."),
    resume: Optional[Path] = typer.Option(None, help="A sweep folder to finish: runs what is missing or failed "
                                                       "[default: none: a new sweep]."),
    progress: bool = typer.Option(True, help="Show the progress display."),
):
    """Run a scenario over many seeds and presets on Dask, each model run a task; resumable."""
    from . import sweep as sweeps
    from .progress import SweepDisplay
    from .runner import make_request

    if resume is not None:
        if scenario is not None:
            raise UserError("--resume: give the sweep folder only (its plan holds the scenario and options)")
        folder = resume
        sweeps.read_plan(folder)
    else:
        if scenario is None:
            raise UserError("a scenario is needed (or --resume SWEEP_DIR)")
        chosen = _comma_list(models)
        make_request(scenario, chosen, horizon, None, "paper", out)  # the scenario and options, checked
        plan = sweeps.plan_for(scenario, sweeps.parse_seeds(seeds), tuple(_comma_list(params)),
                               tuple(chosen or MODELS), horizon)
        sweeps.pairs(plan, out)  # every seed and preset, checked before the folder exists
        if scheduler:
            sweeps.check_scheduler(scheduler)
        folder = sweeps.new_sweep(plan, out)
    typer.echo(f"sweep folder: {folder}")
    with SweepDisplay(progress) as display:
        try:
            outcome = sweeps.execute(folder, scheduler, workers, display.update)
        except KeyboardInterrupt as exc:
            display.stop()
            terminated = isinstance(exc, _Terminated)
            typer.echo(f"{'terminated' if terminated else 'interrupted'}: the completed model runs are kept; "
                       f"finish with: liftbench sweep --resume {folder}", err=True)
            raise typer.Exit(143 if terminated else 130) from None
    typer.echo(f"{outcome.done} model runs done, {outcome.skipped} done before, {len(outcome.failed)} failed, "
               f"in {outcome.wall_time_s:.1f} s")
    if outcome.warning:
        typer.echo(f"warning: {outcome.warning}", err=True)
    for task, error in outcome.failed.items():
        typer.echo(f"failed: {task}: {error}", err=True)
    if outcome.failed:
        typer.echo(f"rerun the failed ones with: liftbench sweep --resume {folder}", err=True)
        raise typer.Exit(1)
    typer.echo(f"sweep complete: {folder}")


def _run_folder(target: Optional[str], results: Path) -> Path:
    from .config import scenario_name
    from .store import resolve_run

    return resolve_run(scenario_name(target) if target is not None else None, results)


RESULTS_OPTION = typer.Option(RESULTS, "--results", help="Results root to find runs by scenario name in.")
RUN_ARGUMENT = typer.Argument(None, help="Scenario name or file (its latest run) or a run folder "
                                         "[default: the newest run].")


@app.command()
@user_errors
def compare(
    target: Optional[str] = typer.Argument(None, help="Scenario name or file (its latest run), a run folder or a sweep folder [default: the newest run]."),
    agg: float = typer.Option(300, help="Aggregation period (s), a multiple of the 60 s base period."),
    ref: Optional[str] = typer.Option(None, help="Reference model [default: the scenario's: lwr for lanedrop, micro for corridor]."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models to compare [default: all in the run]."),
    threshold: float = typer.Option(60, help="Congestion threshold (veh/km) for onset, dissipation, minutes congested."),
    edges: Optional[str] = typer.Option(None, help="Comma-separated edges [default: the scenario's observed edges, else the --top densest]."),
    top: int = typer.Option(12, min=1, help="Without --edges or observed edges: show the N edges with the largest reference density."),
    until_gridlock: bool = typer.Option(False, help="Only the time before the first deadlock of any model (vehicles "
                                                    "standing still for more than 300 s at the horizon)."),
    results: Path = RESULTS_OPTION,
):
    """Density figure, heat map and error metrics of every model against a reference."""
    from .analysis import travel_time_summary
    from .evaluate import Run
    from .evaluate import compare as run_compare

    if _is_sweep(target):
        if until_gridlock:
            raise UserError("--until-gridlock: compares one run (each seed of a sweep deadlocks at its own time)")
        return _compare_sweep(Path(target), agg, ref, models, threshold, edges, top)
    run = Run.load(_run_folder(target, results))
    result = run_compare(run, agg, ref, _comma_list(models), threshold, _comma_list(edges), top, until_gridlock)
    number = lambda v: f"{v:.1f}"  # noqa: E731
    typer.echo(f"edges shown: {result.selection.reason}")
    typer.echo(result.metrics.to_string(index=False, float_format=number))
    typer.echo("\nnetwork, every edge (RMSE in veh/km; VHT, VKT: vehicle-hours and -kilometres travelled):")
    typer.echo(result.network.to_string(index=False, float_format=number))
    typer.echo("")
    typer.echo(travel_time_summary(result.travel_times).to_string(index=False, float_format=number))
    for line in result.failed:
        typer.echo(f"note: {line}", err=True)
    typer.echo(f"written: {result.folder}")


def _is_sweep(target: Optional[str]) -> bool:
    from .sweep import SWEEP_FILE

    return target is not None and (Path(target) / SWEEP_FILE).is_file()


def _compare_sweep(folder: Path, agg, ref, models, threshold, edges, top) -> None:
    from .evaluate import SweepRuns, compare_sweep

    result = compare_sweep(SweepRuns.load(folder), agg, ref, _comma_list(models), threshold, _comma_list(edges), top)
    number = lambda v: f"{v:.2f}"  # noqa: E731
    rmse = result.summary[result.summary["metric"] == "rmse"].drop(columns="metric")
    typer.echo(f"{result.seeds} seeds; edges shown: {result.selection.reason}")
    typer.echo("density RMSE against the same seed's reference (veh/km): mean, sd and 95 % interval over seeds")
    typer.echo(rmse.to_string(index=False, float_format=number))
    typer.echo("\nRMSE, model a against model b: share of seeds a is lower, mean a - b, Wilcoxon p")
    pairs = result.pairwise.assign(p_wilcoxon=[f"{p:.2g}" for p in result.pairwise["p_wilcoxon"]])
    typer.echo(pairs.to_string(index=False, float_format=number))
    for name in result.missing:
        typer.echo(f"note: {name} is not complete and was left out", err=True)
    typer.echo(f"written: {result.folder}")


@app.command()
@user_errors
def fd(
    target: Optional[str] = typer.Argument(None, help="Scenario name or file (its latest run), a run folder or a sweep folder (its seeds pooled) [default: the newest run]."),
    agg: float = typer.Option(60, help="Aggregation period (s) of the traffic states, a multiple of 60 s."),
    edges: Optional[str] = typer.Option(None, help="Comma-separated edges [default: the scenario's observed edges]."),
    params: Optional[str] = typer.Option(None, help="Preset whose LIFT tau_f, tau_j build the FD [default: the run's]."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models [default: all in the run]."),
    ref: Optional[str] = typer.Option(None, help="Reference model, listed and drawn first [default: the scenario's]."),
    results: Path = RESULTS_OPTION,
):
    """Flow-density states of every model against the theoretical fundamental diagram."""
    from .evaluate import Run
    from .evaluate import fd as run_fd

    pooled = None
    if _is_sweep(target):
        from .evaluate import SweepRuns

        pooled = SweepRuns.load(Path(target))
        run = pooled.runs[0]
    else:
        run = Run.load(_run_folder(target, results))
    result = run_fd(run, agg, _comma_list(edges), params, _comma_list(models), ref, pooled)
    typer.echo(result.metrics.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    for line in result.failed:
        typer.echo(f"note: {line}", err=True)
    typer.echo(f"written: {result.folder}")


@app.command()
@user_errors
def timespace(
    target: Optional[str] = RUN_ARGUMENT,
    route: Optional[str] = typer.Option(None, help="Comma-separated edges of the route, in order [default: the "
                                                   "route the most vehicles take]."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models [default: all in the run]."),
    ref: Optional[str] = typer.Option(None, help="Reference model, drawn first [default: the scenario's]."),
    agg: float = typer.Option(60, help="Aggregation period (s), a multiple of 60 s."),
    trajectories: bool = typer.Option(False, help="Draw micro's (if the run recorded them: run --trajectories) "
                                                  "and LIFT's vehicle trajectories over the density."),
    results: Path = RESULTS_OPTION,
):
    """Time-space diagram of a route: density by time and distance, per model, and its
    difference to the reference."""
    from .evaluate import Run
    from .views.timespace import timespace as draw_timespace

    run = Run.load(_run_folder(target, results))
    folder, _, notes = draw_timespace(run, _comma_list(route), _comma_list(models), ref, agg, trajectories)
    for note in notes:
        typer.echo(f"note: {note}", err=True)
    typer.echo(f"written: {folder}")


@app.command()
@user_errors
def ncurves(
    target: Optional[str] = RUN_ARGUMENT,
    edges: Optional[str] = typer.Option(None, help="Comma-separated edges [default: the scenario's observed edges, "
                                                   "else the 12 densest]."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models [default: all in the run]."),
    ref: Optional[str] = typer.Option(None, help="Reference model, drawn bold [default: the scenario's]."),
    results: Path = RESULTS_OPTION,
):
    """Cumulative counts at the upstream and downstream end of each edge, every model."""
    from .evaluate import Run
    from .views.ncurves import ncurves as draw_ncurves

    run = Run.load(_run_folder(target, results))
    folder, _ = draw_ncurves(run, _comma_list(edges), _comma_list(models), ref)
    typer.echo(f"written: {folder}")


@app.command()
@user_errors
def export(
    target: Optional[str] = RUN_ARGUMENT,
    csv: bool = typer.Option(False, "--csv/--no-csv", help="Write the edge table as one CSV (the edges.csv of older runs)."),
    results: Path = RESULTS_OPTION,
):
    """Write a run's stored tables in another format, into RUN/export/."""
    from . import staging
    from .edge_table import CSV, export_csv
    from .evaluate import Run

    if not csv:
        raise UserError("export: name a format: --csv")
    run = Run.load(_run_folder(target, results))
    final = run.folder / "export"
    with staging.replacing(final) as out:
        export_csv(run.edge_store, out / CSV)
    typer.echo(f"written: {final / CSV}")


@app.command()
@user_errors
def report(
    target: str = typer.Argument("corridor", help="Scenario name, scenario YAML or .sumocfg (its newest run with "
                                                  "--params), a run folder, or a sweep folder."),
    params: str = typer.Option("paper", help="For a scenario: the preset whose newest run is reported (run if "
                                             "there is none)."),
    agg: float = typer.Option(300, help="Aggregation period (s) of the density comparison."),
    fd_agg: float = typer.Option(60, help="Aggregation period (s) of the FD states."),
    ref: Optional[str] = typer.Option(None, help="Reference model [default: the scenario's: lwr for lanedrop, micro for corridor]."),
    progress: bool = typer.Option(True, help="Show progress bars if a run is needed."),
    out: Path = typer.Option(RESULTS, help="Results root holding the scenario's runs."),
):
    """Write RUN_DIR/report.md (figures, metrics, parameters, versions; runs only what is
    missing) and list it in results/<scenario>/report.md; for a sweep, SWEEP_DIR/report.md."""
    from .report import write_report, write_sweep_report

    if _is_sweep(target):
        path = write_sweep_report(Path(target), agg, fd_agg, ref)
    else:
        path = write_report(target, out, agg, fd_agg, ref, show_progress=progress, preset=params)
    typer.echo(f"written: {path}")


@app.command()
@user_errors
def calibrate(
    scenario: str = typer.Argument(..., help="Scenario name or YAML path."),
    sigma: Optional[float] = typer.Option(None, help="Micro driver imperfection for the tests [default: the preset's]."),
    seeds: int = typer.Option(3, max=100, help="Micro runs with seeds seed, seed+1, ... (they differ when sigma > 0)."),
    cycles: Optional[int] = typer.Option(None, help="Signal cycles per run [default: 12 signalized, 4 motorway]."),
    out: Optional[Path] = typer.Option(None, help="Preset to write [default: <figures>/<scenario>-calibrated.yaml; "
                                                  "configs/<scenario>-calibrated.yaml replaces the shipped one]."),
    figures: Path = typer.Option(RESULTS / "calibration", help="Folder for the fit figure (and the preset)."),
    gap_seconds: Optional[float] = typer.Option(None, help="Measured time of each gap-acceptance run on a network's "
                                                           "test junctions, after 300 s of warm-up [default: 1800]."),
):
    """Measure micro SUMO on small test networks and derive MESO and LIFT parameters from it:
    a corridor or lane drop on its own approach, any other network on test junctions of each
    of its movement types (saturation headways, free-flow delays, gap acceptance)."""
    from .calibration import calibrate as run_calibration
    from .calibration import summary_rows

    cal = run_calibration(scenario, sigma, seeds, cycles, out, figures, gap_seconds=gap_seconds)
    width = max(len(r[0]) for r in summary_rows(cal))
    typer.echo(f"{'':<{width}}  {'calibrated / measured':<34}  paper")
    for name, value, paper in summary_rows(cal):
        typer.echo(f"{name:<{width}}  {value:<34}  {paper}")
    for key, why in cal.reasons.items():
        typer.echo(f"{key}: {why}")
    typer.echo(f"preset: {cal.preset_path}\nfigure: {cal.figure}")
    for path in getattr(cal, "files", ()):
        typer.echo(f"table: {path}")


@app.command()
@user_errors
def clean(
    out: Path = typer.Option(RESULTS, help="Results root to clean."),
    dry_run: bool = typer.Option(False, help="List what would be removed, remove nothing."),
):
    """Remove what liftbench made and left: failed runs (.failed-*), the half-written folders
    of killed runs (.partial) and a killed sweep's scratch; nothing else, never outside --out."""
    from .store import clean as clean_results

    cleaning = clean_results(out, dry_run)
    verb = "would remove" if dry_run else "removed"
    for path in cleaning.removed:
        typer.echo(f"{verb} {path}")
    for path in cleaning.kept:
        typer.echo(f"kept {path} (its run is still going)")
    typer.echo(f"{len(cleaning.removed)} {'to remove' if dry_run else 'removed'}")


# what an option's value is, for the help: "--horizon SECONDS", not "--horizon <float>"
METAVARS = {
    "horizon": "SECONDS", "agg": "SECONDS", "fd_agg": "SECONDS", "seed": "N", "seeds": "SEEDS",
    "repeat": "N", "vehicles": "N", "workers": "N", "top": "N", "cycles": "N", "models": "MODELS",
    "params": "PRESET", "out": "DIR", "figures": "DIR", "resume": "SWEEP_DIR", "threshold": "VEH_PER_KM",
    "sizes": "SIDES", "scheduler": "ADDRESS", "sigma": "X", "edges": "EDGES", "ref": "MODEL",
    "scenario": "SCENARIO", "target": "TARGET", "route": "EDGES", "uxsim_core": "CORE", "gap_seconds": "SECONDS",
}


def command():
    """The click command of the app, with the metavars above (typer would show the
    Python type)."""
    group = typer.main.get_command(app)
    for sub in group.commands.values():
        for param in sub.params:
            if param.param_type_name == "argument":
                param.metavar = METAVARS.get(param.name, param.name.upper())
                param.display_type_rich = lambda ctx: None  # the name says it: no "<str>" after it
            elif not param.is_flag:
                param.metavar = METAVARS.get(param.name, param.name.upper())
    return group


def main(argv: Optional[List[str]] = None) -> int:
    """The ``liftbench`` entry point (``argv`` None: the process's arguments): the app, with
    usage errors (a missing argument, an option that is not a number) in one line and exit
    code 2; returns the exit code."""
    try:
        code = command().main(args=argv, prog_name="liftbench", standalone_mode=False)
    except typer.Abort:
        typer.echo("interrupted: stopped, nothing of it kept", err=True)
        return 130
    except typer.TyperException as exc:  # typer's click: UsageError, BadParameter, ...
        if not exc.format_message():  # no arguments at all: the help, already printed
            return 0
        ctx = getattr(exc, "ctx", None)
        hint = f" (see: {ctx.command_path} --help)" if ctx is not None else ""
        typer.echo(f"error: {exc.format_message()}{hint}", err=True)
        return getattr(exc, "exit_code", 2)
    return code if isinstance(code, int) else 0
