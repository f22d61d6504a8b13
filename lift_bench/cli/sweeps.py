"""The sweep command: seeds x presets of one scenario on Dask, resumable."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..models import DEFAULT_MODELS
from ..errors import UserError
from .common import RESULTS, Terminated, app, comma_list, user_errors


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
    from .. import sweep as sweeps
    from .. import sweep_plan
    from ..progress import SweepDisplay
    from ..runner import make_request

    if resume is not None:
        if scenario is not None:
            raise UserError("--resume: give the sweep folder only (its plan holds the scenario and options)")
        folder = resume
        sweep_plan.read_plan(folder)
    else:
        if scenario is None:
            raise UserError("a scenario is needed (or --resume SWEEP_DIR)")
        chosen = comma_list(models)
        make_request(scenario, chosen, horizon, None, "paper", out)  # the scenario and options, checked
        plan = sweep_plan.plan_for(scenario, sweep_plan.parse_seeds(seeds), tuple(comma_list(params)),
                               tuple(chosen or DEFAULT_MODELS), horizon)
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
            terminated = isinstance(exc, Terminated)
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
