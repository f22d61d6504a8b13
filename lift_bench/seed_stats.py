"""Numbers over seeds: how a metric varies with the demand's draw, and whether one model
beats another on it.

Pure functions on tidy tables. Each seed's metrics are computed against the same seed's
reference (paired by seed), then summarised: mean and 95 % confidence interval of the mean
(Student's t over the seeds), and for each pair of models the share of seeds on which one
has the lower error, with a Wilcoxon signed-rank test on the paired differences. A
``series`` is a model, or a model under one preset when a sweep has several.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd

NETWORK = "(network)"  # the row over every edge and interval of the run
PAIRWISE_COLUMNS = ["edge", "a", "b", "seeds", "a_better_share", "mean_a_minus_b", "p_wilcoxon"]
SUMMARY_METRICS = ["rmse", "mae", "bias", "peak", "congested_min"]


def network_errors(agg: pd.DataFrame, ref: str) -> pd.DataFrame:
    """Per model: RMSE, MAE and bias of density against ``ref`` over every (edge,
    interval) cell of ``agg`` at once."""
    wide = agg.pivot_table(index=["edge", "begin"], columns="model", values="density", sort=False)
    rows = []
    for model in wide.columns:
        diff = (wide[model] - wide[ref]).to_numpy()
        rows.append({"model": model, "edge": NETWORK, "rmse": float(np.sqrt(np.mean(diff**2))),
                     "mae": float(np.mean(np.abs(diff))), "bias": float(np.mean(diff)),
                     "peak": float(wide[model].max())})
    return pd.DataFrame(rows)


def summary(per_seed: pd.DataFrame, metrics=SUMMARY_METRICS) -> pd.DataFrame:
    """Per (series, edge, metric): seeds, mean, standard deviation and the 95 % confidence
    interval of the mean."""
    from scipy import stats  # here, not at the top: its import is a second of every command that reads a run

    rows = []
    for (series, edge), block in per_seed.groupby(["series", "edge"], sort=False):
        for metric in metrics:
            values = block[metric].dropna().to_numpy(dtype=float)
            n = len(values)
            mean = float(values.mean()) if n else math.nan
            sd = float(values.std(ddof=1)) if n > 1 else math.nan
            half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)) if n > 1 else math.nan
            rows.append({"series": series, "edge": edge, "metric": metric, "seeds": n, "mean": mean, "sd": sd,
                         "ci95_low": mean - half, "ci95_high": mean + half})
    return pd.DataFrame(rows)


def pairwise(per_seed: pd.DataFrame, series: list[str], metric: str = "rmse") -> pd.DataFrame:
    """Per edge and pair of series (A, B): on how many of the seeds both have, A's
    ``metric`` is lower; the mean of A - B; the two-sided Wilcoxon signed-rank p-value of
    the paired differences (exact for small samples; nan when every difference is 0)."""
    from scipy import stats  # see summary

    rows = []
    for edge, block in per_seed.groupby("edge", sort=False):
        wide = block.pivot_table(index="seed", columns="series", values=metric)
        for a, b in itertools.combinations([s for s in series if s in wide.columns], 2):
            both = wide[[a, b]].dropna()
            diff = (both[a] - both[b]).to_numpy()
            n = len(diff)
            p = float(stats.wilcoxon(diff).pvalue) if n and np.any(diff != 0) else math.nan
            rows.append({"edge": edge, "a": a, "b": b, "seeds": n,
                         "a_better_share": float(np.mean(diff < 0)) if n else math.nan,
                         "mean_a_minus_b": float(diff.mean()) if n else math.nan, "p_wilcoxon": p})
    return pd.DataFrame(rows, columns=PAIRWISE_COLUMNS)


def density_bands(aggs: pd.DataFrame, low: float = 5.0, high: float = 95.0) -> pd.DataFrame:
    """Per (series, edge, interval): mean density over the seeds and its ``low``-``high``
    percentile band. ``aggs`` holds every seed's aggregated series, with a ``seed`` column."""
    grouped = aggs.groupby(["series", "edge", "begin", "end"], sort=False)["density"]
    out = grouped.agg(mean="mean", seeds="count").reset_index()
    out["low"] = grouped.quantile(low / 100).to_numpy()
    out["high"] = grouped.quantile(high / 100).to_numpy()
    return out
