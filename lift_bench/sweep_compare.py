"""The comparison of a sweep's runs: every seed's metrics against the same seed's
reference, their means with confidence intervals, the pairwise model comparison
(``seed_stats``) and the density bands over seeds, written into the sweep folder's
``compare-<agg>s-t<threshold>/``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import analysis, plots, seed_stats, staging
from .errors import UserError
from .evaluate import TOP_EDGES, EdgeSelection, SweepRuns, markdown_table, moved, output_name


@dataclass(frozen=True)
class SweepCompareResult:
    folder: Path
    summary: pd.DataFrame
    pairwise: pd.DataFrame
    selection: EdgeSelection
    figures: list[Path]
    seeds: int
    missing: list[str]


def compare_sweep(sweep_runs: SweepRuns, agg: float, ref: str | None, models, threshold: float, edges=None,
                  top: int = TOP_EDGES) -> SweepCompareResult:
    """Every seed's metrics against the same seed's reference, then their mean and 95 %
    interval over seeds, the pairwise comparison of the models on RMSE, and the density
    of each model over the seeds as its mean with a 5-95 % band."""
    if not 0 <= threshold < math.inf:
        raise UserError(f"--threshold {threshold:g}: must be a number >= 0 (veh/km)")
    first = sweep_runs.runs[0]
    models = first.models(models)
    ref = ref or first.reference
    if ref not in models:
        raise UserError(f"--ref: reference model {ref!r} is not among the compared models ({', '.join(models)})")
    selection = first.edges(edges, ref, top)
    per_seed, shown = [], []
    for run in sweep_runs.runs:
        every_edge = run.aggregated(models, run.all_edges, agg)
        metrics = pd.concat([analysis.density_metrics(every_edge, ref, threshold),
                             seed_stats.network_errors(every_edge, ref)], ignore_index=True)
        for frame in (metrics, every_edge):
            frame.insert(0, "seed", run.manifest["seed"])
            frame.insert(1, "preset", run.manifest["preset"])
            frame.insert(2, "series", [sweep_runs.series(run, m) for m in frame["model"]])
        per_seed.append(metrics)
        shown.append(every_edge[every_edge["edge"].isin(selection.edges)])
    per_seed = pd.concat(per_seed, ignore_index=True)
    series = list(dict.fromkeys(per_seed.loc[per_seed["model"] != ref, "series"]))  # the reference is no contender
    wanted = [*selection.edges, seed_stats.NETWORK]
    summary = seed_stats.summary(per_seed[per_seed["edge"].isin(wanted)])
    pairs = seed_stats.pairwise(per_seed[per_seed["edge"].isin(wanted)], series)
    bands = seed_stats.density_bands(pd.concat(shown, ignore_index=True))
    final = sweep_runs.folder / output_name("compare", agg, ref, first.reference, edges, threshold)
    with staging.replacing(final) as out:
        per_seed.to_csv(out / "metrics_per_seed.csv", index=False, float_format="%.3f")
        summary.to_csv(out / "metrics_ci.csv", index=False, float_format="%.3f")
        (out / "metrics_ci.md").write_text(markdown_table(summary))
        pairs.to_csv(out / "pairwise.csv", index=False, float_format="%.4g")
        (out / "pairwise.md").write_text(markdown_table(pairs, digits=3))
        bands.to_csv(out / "density_bands.csv", index=False, float_format="%.3f")
        seeds = sorted({r.manifest["seed"] for r in sweep_runs.runs})
        title = (f"{first.manifest['scenario']}: {agg / 60:g}-minute density over {len(seeds)} seeds, mean and "
                 f"5-95 % band, reference {ref}; edges: {selection.reason}")
        order = [s for s in dict.fromkeys(bands["series"]) if s.split(" [")[0] == ref] + \
            [s for s in dict.fromkeys(bands["series"]) if s.split(" [")[0] != ref]
        figures = plots.density_bands(bands, selection.edges, order, ref, threshold, title, out / "density_band")
    return SweepCompareResult(final, summary, pairs, selection, moved(figures, out, final), len(seeds),
                              sweep_runs.missing)
