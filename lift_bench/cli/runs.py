"""Commands that build scenarios and run models: build, run, bench."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UserError
from ..models import DEFAULT_MODELS, OPT_IN
from .common import RESULTS, app, comma_list, user_errors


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
    from ..config import with_overrides
    from ..runner import check_out_root
    from ..scenarios import build as build_scenario
    from ..scenarios import load_scenario

    sc = with_overrides(load_scenario(scenario, horizon), seed, horizon)
    folder = out or Path("scenarios") / "generated" / sc.name
    check_out_root(folder)
    built = build_scenario(sc, folder)
    typer.echo(f"built {sc.name} (seed {sc.seed}) in {built.folder}")


@app.command()
@user_errors
def run(
    scenario: str = typer.Argument(..., help="Built-in scenario (corridor, lanedrop, grid), a scenario YAML or a .sumocfg."),
    models: Optional[str] = typer.Option(None, help=f"Comma-separated models [default: all installed but {','.join(OPT_IN)}: "
                                                                   f"{','.join(DEFAULT_MODELS)}]."),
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
    from ..runner import FAILED_SUFFIX, execute, make_request
    from ..store import read_manifest

    request = make_request(scenario, comma_list(models), horizon, seed, params, out, sigma, trajectories, uxsim_core,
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
    out: Path = typer.Option(RESULTS, help="Results root: the table goes to <out>/<scenario>/bench/ "
                                           "(bench.csv, ratios.csv; with --sizes also the exponents and figure)."),
):
    """Time each model on a scenario, one at a time: wall time, peak memory, lift/meso-ltm
    ratio, written to bench.csv; with --sizes, a sweep of grid sizes, with its log-log figure."""
    from ..bench import benchmark, exponents, format_table, sweep, write_benches
    from ..runner import make_request

    request = make_request(scenario, comma_list(models), horizon, None, params, out)
    if sizes is None and vehicles is None:
        benches = [benchmark(request, repeat)]
    else:
        try:
            sides = [int(s) for s in comma_list(sizes)] if sizes else [None]
        except ValueError:
            raise UserError(f"--sizes {sizes}: expected comma-separated integers") from None
        benches = sweep(request, sides, vehicles, repeat)
    for b in benches:
        typer.echo(format_table(b, request.horizon) + ("\n" if len(benches) > 1 else ""))
    folder = write_benches(benches, Path(out) / request.scenario.name / "bench")
    if len(benches) > 1:
        for row in exponents(benches):
            typer.echo(f"cost exponent of {row['model']} in vehicle-link events: {row['cost_exponent']:.2f}")
    typer.echo(f"written: {folder}")
