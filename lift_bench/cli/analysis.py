"""Commands that read runs: compare, fd, timespace, ncurves, export, report."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UserError
from .common import RESULTS, app, comma_list, user_errors

RESULTS_OPTION = typer.Option(RESULTS, "--results", help="Results root to find runs by scenario name in.")
RUN_ARGUMENT = typer.Argument(None, help="Scenario name or file (its latest run) or a run folder "
                                         "[default: the newest run].")


def run_folder(target: Optional[str], results: Path) -> Path:
    """The run folder a command's target names (``RUN_ARGUMENT``)."""
    from ..scenarios import scenario_name
    from ..store import resolve_run

    return resolve_run(scenario_name(target) if target is not None else None, results)


def is_sweep(target: Optional[str]) -> bool:
    from ..sweep_plan import SWEEP_FILE

    return target is not None and (Path(target) / SWEEP_FILE).is_file()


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
    from ..analysis import travel_time_summary
    from ..evaluate import Run
    from ..evaluate import compare as run_compare

    if is_sweep(target):
        if until_gridlock:
            raise UserError("--until-gridlock: compares one run (each seed of a sweep deadlocks at its own time)")
        return _compare_sweep(Path(target), agg, ref, models, threshold, edges, top)
    run = Run.load(run_folder(target, results))
    result = run_compare(run, agg, ref, comma_list(models), threshold, comma_list(edges), top, until_gridlock)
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


def _compare_sweep(folder: Path, agg, ref, models, threshold, edges, top) -> None:
    from ..evaluate import SweepRuns
    from ..sweep_compare import compare_sweep

    result = compare_sweep(SweepRuns.load(folder), agg, ref, comma_list(models), threshold, comma_list(edges), top)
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
    from ..evaluate import Run
    from ..diagrams import fd as run_fd

    pooled = None
    if is_sweep(target):
        from ..evaluate import SweepRuns

        pooled = SweepRuns.load(Path(target))
        run = pooled.runs[0]
    else:
        run = Run.load(run_folder(target, results))
    result = run_fd(run, agg, comma_list(edges), params, comma_list(models), ref, pooled)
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
    from ..evaluate import Run
    from ..views.timespace import timespace as draw_timespace

    run = Run.load(run_folder(target, results))
    folder, _, notes = draw_timespace(run, comma_list(route), comma_list(models), ref, agg, trajectories)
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
    from ..evaluate import Run
    from ..views.ncurves import ncurves as draw_ncurves

    run = Run.load(run_folder(target, results))
    folder, _ = draw_ncurves(run, comma_list(edges), comma_list(models), ref)
    typer.echo(f"written: {folder}")


@app.command()
@user_errors
def export(
    target: Optional[str] = RUN_ARGUMENT,
    csv: bool = typer.Option(False, "--csv/--no-csv", help="Write the edge table as one CSV (the edges.csv of older runs)."),
    results: Path = RESULTS_OPTION,
):
    """Write a run's stored tables in another format, into RUN/export/."""
    from .. import staging
    from ..edge_table import CSV, export_csv
    from ..evaluate import Run

    if not csv:
        raise UserError("export: name a format: --csv")
    run = Run.load(run_folder(target, results))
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
    from ..report import write_report, write_sweep_report

    if is_sweep(target):
        path = write_sweep_report(Path(target), agg, fd_agg, ref)
    else:
        path = write_report(target, out, agg, fd_agg, ref, show_progress=progress, preset=params)
    typer.echo(f"written: {path}")
