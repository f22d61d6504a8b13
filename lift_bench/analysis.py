"""Numbers that say how far each model is from the reference and from kinematic-wave theory.

Pure functions on tidy tables (see ``measures``): metrics of density series against a
reference model, per-route travel times, and flow-density states against the triangular
(or, when tau_f exceeds l_eff / v + tau_j, trapezoidal) fundamental diagram of LIFT's
parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import UserError

METRIC_COLUMNS = [
    "model", "edge", "rmse", "mae", "bias", "peak", "onset_min", "onset_diff_min",
    "dissipation_min", "dissipation_censored", "dissipation_diff_min", "congested_min",
]


def congestion_window(begin: np.ndarray, end: np.ndarray, density: np.ndarray, threshold: float):
    """(onset, dissipation, minutes congested, censored): begin of the first and end of the
    last interval above ``threshold`` (NaN if none), the total length of such intervals, and
    whether the congestion lasts to the end of the series: then its dissipation is not seen,
    only that it comes after the end (a censored time)."""
    above = density > threshold
    if not above.any():
        return np.nan, np.nan, 0.0, False
    return (begin[above][0] / 60.0, end[above][-1] / 60.0, float((end - begin)[above].sum() / 60.0),
            bool(above[-1]))


def density_metrics(agg: pd.DataFrame, ref: str, threshold: float) -> pd.DataFrame:
    """Per (model, edge): errors of density against ``ref`` and congestion timing.

    bias = mean(model - ref): negative means the model underestimates congestion.
    The reference itself gets a row too (zero errors), so its timing is in the table.
    """
    models = list(dict.fromkeys(agg["model"]))
    if ref not in models:
        raise UserError(f"reference model {ref!r} is not in this run (models: {', '.join(models)})")
    wide = agg.pivot_table(index=["edge", "begin"], columns="model", values="density", sort=False)
    ends = agg.drop_duplicates(["edge", "begin"]).set_index(["edge", "begin"])["end"]
    rows = []
    for edge in dict.fromkeys(agg["edge"]):
        block = wide.loc[edge].sort_index()
        begin = block.index.to_numpy(dtype=float)
        end = ends.loc[edge].reindex(block.index).to_numpy(dtype=float)
        r_on, r_off, _, r_censored = congestion_window(begin, end, block[ref].to_numpy(), threshold)
        for model in models:
            d = block[model].to_numpy()
            diff = d - block[ref].to_numpy()
            on, off, minutes, censored = congestion_window(begin, end, d, threshold)
            rows.append({
                "model": model, "edge": edge,
                "rmse": float(np.sqrt(np.mean(diff**2))), "mae": float(np.mean(np.abs(diff))),
                "bias": float(np.mean(diff)), "peak": float(d.max()),
                "onset_min": on, "onset_diff_min": on - r_on,
                "dissipation_min": off, "dissipation_censored": censored,
                # a difference of times one of which is only a lower bound is no number
                "dissipation_diff_min": np.nan if censored or r_censored else off - r_off,
                "congested_min": minutes,
            })
    return pd.DataFrame(rows, columns=METRIC_COLUMNS)


ALL_ROUTES = "(all)"


def route_travel_times(trips: pd.DataFrame) -> pd.DataFrame:
    """Per (model, route), then per model over all routes (route ``(all)``): vehicles
    (every departure: the same in every model), finished trips, their mean travel time
    (s), unfinished trips (never inserted or still on the way at the horizon).

    ``trips`` has columns model, route, duration, finished.
    """
    trips = trips.assign(finished_duration=trips["duration"].where(trips["finished"]))
    both = pd.concat([trips, trips.assign(route=ALL_ROUTES)], ignore_index=True)
    out = both.groupby(["model", "route"], sort=False).agg(
        vehicles=("finished", "size"),
        finished=("finished", "sum"),
        mean_travel_time_s=("finished_duration", "mean"),
        unfinished=("finished", lambda f: int((~f).sum())),
    )
    return out.reset_index().astype({"vehicles": int, "finished": int, "unfinished": int})


def travel_time_summary(travel: pd.DataFrame, max_routes: int = 12) -> pd.DataFrame:
    """The table to print: every route when there are few, else only the ``(all)`` rows."""
    if travel["route"].nunique() - 1 > max_routes:
        return travel[travel["route"] == ALL_ROUTES].reset_index(drop=True)
    return travel


NETWORK_COLUMNS = ["model", "edges", "rmse_median", "rmse_p90", "rmse_max", "congested_edges",
                   "rmse_median_congested", "vht_h", "vht_diff_pct", "vkt_km", "mean_speed_kmh"]
CONGESTED = 25.0  # veh/km per lane: an edge the reference congests reaches it in some interval


def network_metrics(agg: pd.DataFrame, per_edge: pd.DataFrame, ref: str) -> pd.DataFrame:
    """Per model, over every edge of ``agg``: the distribution of per-edge density RMSE
    against ``ref`` (median, 90th percentile, max; veh/km; ``per_edge`` is
    ``density_metrics(agg, ref, ...)``), and the median over the edges ``ref`` congests (a
    density above ``CONGESTED`` per lane in some interval: on a city most edges are nearly
    empty, and their RMSE says little), vehicle-hours and vehicle-kilometres travelled
    (Edie's totals: sampled seconds and distance), VHT relative to ``ref`` and the
    network's space-mean speed VKT / VHT."""
    totals = agg.groupby("model", sort=False)[["sampled_seconds", "distance"]].sum()
    ref_vht = totals.loc[ref, "sampled_seconds"] / 3600.0
    reference = agg[agg["model"] == ref]
    congested = set(reference.loc[reference["density"] / reference["lanes"] > CONGESTED, "edge"])
    rows = []
    for model, block in per_edge.groupby("model", sort=False):
        vht = totals.loc[model, "sampled_seconds"] / 3600.0
        vkt = totals.loc[model, "distance"] / 1000.0
        jammed = block[block["edge"].isin(congested)]
        rows.append({
            "model": model, "edges": len(block),
            "rmse_median": float(block["rmse"].median()), "rmse_p90": float(block["rmse"].quantile(0.9)),
            "rmse_max": float(block["rmse"].max()), "congested_edges": len(jammed),
            "rmse_median_congested": float(jammed["rmse"].median()) if len(jammed) else np.nan,
            "vht_h": vht, "vht_diff_pct": 100.0 * (vht - ref_vht) / ref_vht if ref_vht > 0 else np.nan,
            "vkt_km": vkt, "mean_speed_kmh": vkt / vht if vht > 0 else np.nan,
        })
    return pd.DataFrame(rows, columns=NETWORK_COLUMNS)


def edges_by_density(agg: pd.DataFrame, models) -> list[str]:
    """Edges by decreasing mean density over ``models`` (the reference alone, usually)."""
    sub = agg[agg["model"].isin(models)]
    return edges_by_mean(sub.groupby("edge", sort=False)["density"].mean())


def edges_by_mean(mean: pd.Series) -> list[str]:
    """The edges of a per-edge mean density, by decreasing mean (ties in their order)."""
    return list(mean.sort_values(ascending=False, kind="stable").index)


@dataclass(frozen=True)
class FundamentalDiagram:
    """The LIFT fundamental diagram of one edge: q(k) = min(v k, n / tau_f, w (k_j - k)).

    v free speed (m/s), w = l_eff / tau_j backward wave speed, k_j = n / l_eff jam density.
    """

    speed: float
    lanes: int
    effective_length: float
    tau_f: float
    tau_j: float

    @property
    def capacity(self) -> float:  # veh/h
        return self.lanes / self.tau_f * 3600.0

    @property
    def jam_density(self) -> float:  # veh/km
        return self.lanes / self.effective_length * 1000.0

    @property
    def wave_speed(self) -> float:  # m/s
        return self.effective_length / self.tau_j

    def flow(self, density) -> np.ndarray:
        """FD flow (veh/h) at density (veh/km); zero beyond jam density."""
        k = np.asarray(density, dtype=float)
        free = self.speed * 3.6 * k
        congested = self.wave_speed * 3.6 * (self.jam_density - k)
        return np.clip(np.minimum(np.minimum(free, self.capacity), congested), 0.0, None)


def fd_deviation(density, flow, fd: FundamentalDiagram, tolerance: float = 0.05) -> dict:
    """How states (k, q) sit against the FD envelope.

    share_above: fraction of states with q above the FD by more than ``tolerance`` x
    capacity; mean_excess/max_excess: mean and max of max(0, q - FD(k)) over all states
    (veh/h); rmse: root mean square of q - FD(k) (veh/h).
    """
    k, q = np.asarray(density, float), np.asarray(flow, float)
    if len(k) == 0:
        return {"states": 0, "share_above": np.nan, "mean_excess": np.nan, "max_excess": np.nan, "rmse": np.nan}
    gap = q - fd.flow(k)
    excess = np.clip(gap, 0.0, None)
    return {
        "states": int(len(k)),
        "share_above": float(np.mean(gap > tolerance * fd.capacity)),
        "mean_excess": float(excess.mean()),
        "max_excess": float(excess.max()),
        "rmse": float(np.sqrt(np.mean(gap**2))),
    }
