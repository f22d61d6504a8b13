"""``fd``: a run's traffic states (or a sweep's, pooled) against each edge's triangular
fundamental diagram, written into ``fd-<agg>s/`` (fd-<model>.png, fd-overlay.png/.svg: the
overlay is the vector figure, fd_metrics.csv/.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import analysis, plots, staging
from .errors import UserError
from .evaluate import EdgeSelection, Run, SweepRuns, failed_note, markdown_table, moved, output_name
from .presets import load_preset
from .scenarios.routes import vehicle_mix
from .sumo_tools import road_lanes


@dataclass(frozen=True)
class FdResult:
    folder: Path
    metrics: pd.DataFrame
    selection: EdgeSelection
    figures: list[Path]
    failed: list[str]  # a line per model that failed in the run


def fundamental_diagrams(run: Run, edges, preset: str | None) -> dict[str, analysis.FundamentalDiagram]:
    """Each edge's triangular FD from ``preset``'s LIFT tau_f and tau_j, or (None) from the
    ones the run recorded: a run made with a preset file names it by its stem, which
    need not load again from anywhere else."""
    import sumolib

    scenario, kind = run.manifest["scenario"], run.manifest.get("kind")
    if preset is None:
        recorded = run.manifest["params"]["lift"]
        tau_f, tau_j = float(recorded["tau_f"]), float(recorded["tau_j"])
    else:
        lift = load_preset(preset, scenario, kind).for_scenario(scenario, kind).lift
        tau_f, tau_j = lift.tau_f, lift.tau_j
    try:
        effective_length = vehicle_mix(run.scenario_dir / f"{scenario}.rou.xml").effective_length
        net = sumolib.net.readNet(str(run.net))
    except Exception as exc:  # sumolib and the XML parser raise their own types
        raise UserError(f"{run.scenario_dir}: the run's network or routes cannot be read "
                        f"({type(exc).__name__}: {exc})") from None
    return {
        e: analysis.FundamentalDiagram(net.getEdge(e).getSpeed(), road_lanes(net.getEdge(e)),
                                       effective_length, tau_f, tau_j)
        for e in edges
    }


def fd(run: Run, agg: float, edges, preset: str | None, models=None, ref: str | None = None,
       pooled: SweepRuns | None = None) -> FdResult:
    """``ref`` (None: the scenario's reference), where it ran, is listed and drawn first.
    With ``pooled``, the states of every run of that sweep (``run`` is its first) go into
    one diagram, written into the sweep folder."""
    ref = ref or run.reference
    models = run.models(models)
    if ref in models:
        models = [ref, *(m for m in models if m != ref)]
    name = output_name("fd", agg, ref, run.reference, edges)
    own = not preset or preset == run.manifest["preset"]
    if not own:
        name += f"-params-{Path(preset).stem}"
    selection = run.edges(edges, ref)
    edges = selection.edges
    fds = fundamental_diagrams(run, edges, None if own else preset)
    preset = run.manifest["preset"] if own else preset
    runs = pooled.runs if pooled is not None else [run]
    states = pd.concat([r.aggregated(models, edges, agg) for r in runs], ignore_index=True)
    states = states[states["sampled_seconds"] > 0]  # an empty interval is no traffic state
    rows = []
    for model in models:
        for edge in edges:
            s = states[(states["model"] == model) & (states["edge"] == edge)]
            fd_ = fds[edge]
            rows.append({"model": model, "edge": edge, "capacity": fd_.capacity, "jam_density": fd_.jam_density,
                         **analysis.fd_deviation(s["density"], s["flow"], fd_)})
    metrics = pd.DataFrame(rows)
    final = (pooled.folder if pooled is not None else run.folder) / name
    seeds = f", {len(runs)} seeds pooled" if pooled is not None else ""
    with staging.replacing(final) as out:
        metrics.to_csv(out / "fd_metrics.csv", index=False, float_format="%.4f")
        (out / "fd_metrics.md").write_text(markdown_table(metrics, digits=3)
                                           + "".join(f"\n{line}\n" for line in run.failed_lines()))
        scenario = run.manifest["scenario"]
        drawn = [([model], f"{scenario}: {agg:g}-s traffic states of {model} against the FD (preset {preset}{seeds})",
                  out / f"fd-{model}", ("png",)) for model in models]
        reference = f", reference {ref}" if ref in models else ""
        drawn.append((models, f"{scenario}: {agg:g}-s traffic states of every model against the FD "
                              f"(preset {preset}{reference}{seeds}){failed_note(run)}", out / "fd-overlay", ("png", "svg")))
        figures = plots.fd_scatters(states, edges, fds, drawn)
    return FdResult(final, metrics, selection, moved(figures, out, final), run.failed_lines())
