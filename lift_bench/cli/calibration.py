"""Commands that derive presets and tidy the store: calibrate, clean."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import RESULTS, app, user_errors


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
    from ..calibration import calibrate as run_calibration
    from ..calibration import summary_rows

    cal = run_calibration(scenario, sigma, seeds, cycles, out, figures, gap_seconds=gap_seconds)
    width = max(len(r[0]) for r in summary_rows(cal))
    typer.echo(f"{'':<{width}}  {'calibrated / measured':<34}  paper")
    for name, value, paper in summary_rows(cal):
        typer.echo(f"{name:<{width}}  {value:<34}  {paper}")
    for key, why in cal.reasons.items():
        typer.echo(f"{key}: {why}")
    typer.echo(f"preset: {cal.preset_path}\nfigure: {cal.figure}")
    if getattr(cal, "merge_figure", None):
        typer.echo(f"merge figure: {cal.merge_figure}")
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
    from ..store import clean as clean_results

    cleaning = clean_results(out, dry_run)
    verb = "would remove" if dry_run else "removed"
    for path in cleaning.removed:
        typer.echo(f"{verb} {path}")
    for path in cleaning.kept:
        typer.echo(f"kept {path} (its run is still going)")
    typer.echo(f"{len(cleaning.removed)} {'to remove' if dry_run else 'removed'}")
