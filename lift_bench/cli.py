"""The ``liftbench`` command line: parse options, delegate, turn bad input into exit code 2."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import List, Optional

import typer

from .errors import UserError

app = typer.Typer(
    help=(
        "Benchmark mesoscopic traffic models (SUMO MESO, SUMO meso-LTM, our LIFT) against SUMO's "
        "microscopic simulation and kinematic-wave theory, on the same vehicle departures."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

RESULTS = Path("results")


def _comma_list(value: Optional[str]) -> Optional[List[str]]:
    if value is None:
        return None
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise UserError("expected a comma-separated list, got an empty one")
    return items


def user_errors(func):
    """Print a UserError as one line on stderr and exit 2; a model crash exits 1."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        from .runner import ModelRunError

        try:
            return func(*args, **kwargs)
        except UserError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except ModelRunError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None

    return wrapper


@app.command()
@user_errors
def build(
    scenario: str = typer.Argument(..., help="Built-in scenario name (corridor, lanedrop) or a scenario YAML path."),
    out: Optional[Path] = typer.Option(None, help="Output folder [default: scenarios/generated/<name>]."),
    seed: Optional[int] = typer.Option(None, help="Override the scenario's seed."),
    horizon: Optional[float] = typer.Option(None, help="Override the horizon (s): departures after it are cut."),
):
    """Generate a scenario's SUMO files: plain XML, .net.xml (netconvert), routes, departures.csv."""
    import dataclasses

    from .config import SCENARIO_DIR, load_scenario
    from .scenarios import build as build_scenario

    sc = load_scenario(scenario)
    if seed is not None:
        sc = dataclasses.replace(sc, seed=seed)
    if horizon is not None:
        if horizon <= 0:
            raise UserError(f"--horizon {horizon:g}: must be > 0")
        sc = dataclasses.replace(sc, horizon=horizon)
    built = build_scenario(sc, out or SCENARIO_DIR / "generated" / sc.name)
    typer.echo(f"built {sc.name} (seed {sc.seed}) in {built.folder}")


@app.command()
@user_errors
def run(
    scenario: str = typer.Argument(..., help="Built-in scenario name (corridor, lanedrop) or a scenario YAML path."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models [default: all: micro,meso,meso-ltm,lift]."),
    horizon: Optional[float] = typer.Option(None, help="Simulated seconds, a multiple of 60 [default: the scenario's]."),
    seed: Optional[int] = typer.Option(None, help="Departure seed [default: the scenario's]."),
    params: str = typer.Option("paper", help="Parameter preset name (configs/<name>.yaml) or path."),
    sigma: Optional[float] = typer.Option(None, help="Override micro driver imperfection (Krauss sigma, 0..1)."),
    out: Path = typer.Option(RESULTS, help="Results root: the run goes to <out>/<scenario>/<run-id>/."),
    progress: bool = typer.Option(True, help="Show progress bars."),
):
    """Build a scenario and run every model on the same departures; store edge series."""
    from .runner import execute, make_request

    request = make_request(scenario, _comma_list(models), horizon, seed, params, out, sigma)
    folder = execute(request, show_progress=progress)
    typer.echo(f"run complete: {folder}")


@app.command()
@user_errors
def bench(
    scenario: str = typer.Argument("corridor", help="Scenario name or YAML path."),
    models: Optional[str] = typer.Option(None, help="Comma-separated models [default: all]."),
    horizon: Optional[float] = typer.Option(None, help="Simulated seconds, a multiple of 60 [default: the scenario's]."),
    params: str = typer.Option("paper", help="Parameter preset name or path."),
    repeat: int = typer.Option(3, min=1, help="Runs per model; the fastest counts."),
):
    """Time each model on a scenario, one at a time: wall time, peak memory, lift/meso-ltm ratio."""
    from .bench import benchmark, format_table
    from .runner import make_request

    request = make_request(scenario, _comma_list(models), horizon, None, params, RESULTS)
    stats = benchmark(request, repeat)
    typer.echo(format_table(stats, request.scenario.name, request.horizon))


def main() -> None:  # pragma: no cover - console entry point alias
    app()
