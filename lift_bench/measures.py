"""Edge time series: from edgeData intervals (``edgedata.read``), derive Edie's measures, aggregate to longer periods.

Edie's generalized definitions over an interval of length T on an edge of length L:
density k = total time spent / (T * L), flow q = total distance travelled / (T * L), and
space-mean speed v = q / k. Aggregating to a longer period therefore sums time spent and
distance and divides again; it never averages densities of sub-intervals.

The tidy table has one row per (model, edge, interval):
model, edge, begin, end, length (m), lanes, density (veh/km, all lanes), flow (veh/h),
speed (m/s), sampled_seconds (veh*s), distance (veh*m), entered, left.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import sumolib

from .errors import UserError
from .sumo_tools import road_edges, road_lanes

COLUMNS = [
    "model", "edge", "begin", "end", "length", "lanes", "density", "flow", "speed",
    "sampled_seconds", "distance", "entered", "left",
]
_SUMMED = ["sampled_seconds", "distance", "entered", "left"]


def edge_geometry(net_file: Path) -> pd.DataFrame:
    """Length and car lanes of every road edge of a SUMO network (``sumo_tools.road_edges``)."""
    net = sumolib.net.readNet(str(net_file))
    rows = [(e.getID(), e.getLength(), road_lanes(e)) for e in road_edges(net)]
    return pd.DataFrame(rows, columns=["edge", "length", "lanes"])


def edge_series(raw: pd.DataFrame, geometry: pd.DataFrame, model: str, period: float, horizon: float) -> pd.DataFrame:
    """Complete tidy series for one model: every edge in every interval, empty ones as 0."""
    begins = np.arange(0.0, horizon, period)
    grid = pd.MultiIndex.from_product([geometry["edge"], begins], names=["edge", "begin"]).to_frame(index=False)
    raw = raw[raw["edge"].isin(geometry["edge"])]
    df = grid.merge(raw.drop(columns="end"), on=["edge", "begin"], how="left")
    df[_SUMMED] = df[_SUMMED].fillna(0)
    df["end"] = np.minimum(df["begin"] + period, horizon)
    df = df.merge(geometry, on="edge", how="left")
    df.insert(0, "model", model)
    return with_edie_measures(df)[COLUMNS]


def with_edie_measures(df: pd.DataFrame) -> pd.DataFrame:
    """Add density (veh/km), flow (veh/h) and speed (m/s) from the summed quantities."""
    out = df.copy()
    area = (out["end"] - out["begin"]) * out["length"]  # s * m
    out["density"] = out["sampled_seconds"] / area * 1000.0
    out["flow"] = out["distance"] / area * 3600.0
    with np.errstate(divide="ignore", invalid="ignore"):
        out["speed"] = np.where(out["sampled_seconds"] > 0, out["distance"] / out["sampled_seconds"], 0.0)
    return out


def check_period(period: float, base: float, option: str = "--agg") -> None:
    """An aggregation period must be a positive multiple of the base period (nan, inf and
    periods shorter than the base are not)."""
    if not (math.isfinite(period) and period >= base) or abs(period / base - round(period / base)) > 1e-9:
        raise UserError(f"{option} {period:.15g}: must be a positive multiple of the base period {base:g} s")


def aggregate(series: pd.DataFrame, period: float) -> pd.DataFrame:
    """Aggregate a tidy series to ``period`` seconds, a multiple of its own base period."""
    base = float((series["end"] - series["begin"]).max())
    check_period(period, base)
    df = series.copy()
    df["begin"] = np.floor(df["begin"] / period) * period
    keys = ["model", "edge", "begin"]
    agg = df.groupby(keys, sort=False).agg(
        end=("end", "max"), length=("length", "first"), lanes=("lanes", "first"),
        **{c: (c, "sum") for c in _SUMMED},
    ).reset_index()
    return with_edie_measures(agg)[COLUMNS]


_TEXT = ["model", "edge"]
_NUMBERS = [c for c in COLUMNS if c not in _TEXT]


def read_table(path: Path, models: list[str], horizon: float, base: float) -> pd.DataFrame:
    """A run's ``edges.csv``, checked against what a run writes: these columns, numbers
    that are finite and >= 0, one row per (model, edge, interval), every interval of every
    model's edges from 0 to ``horizon`` (a truncated file would lose a model silently,
    duplicated rows would double densities), and densities that agree with time spent."""
    try:
        df = pd.read_csv(path, dtype={c: str for c in _TEXT}, keep_default_na=False, na_values={})
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        raise UserError(f"{path}: not a readable table: {str(exc).splitlines()[0]}") from None
    problem = table_problem(df, models, horizon, base)
    if problem:
        raise UserError(f"{path}: {problem}")
    return df


def table_problem(df: pd.DataFrame, models: list[str], horizon: float, base: float) -> str | None:
    """What is wrong with an edge table (None if nothing)."""
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        return f"column {missing[0]!r} is missing (columns: {', '.join(COLUMNS)})"
    for column in _NUMBERS:
        values = pd.to_numeric(df[column], errors="coerce")
        bad = ~np.isfinite(values) | (values < 0)
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            return f"row {row + 2}, column {column}: '{df[column].iloc[row]!s}' is not a number >= 0"
        df[column] = values
    if (df["length"] <= 0).any() or (df["lanes"] < 1).any():
        return "an edge has no length or no lane"
    if (df["edge"] == "").any() or (df["model"] == "").any():
        return "a row has no model or no edge"
    extra = sorted(set(df["model"]) - set(models))
    if extra:
        return f"model {extra[0]!r} is not in the manifest's models ({', '.join(models)})"
    duplicated = df.duplicated(["model", "edge", "begin"])
    if duplicated.any():
        row = df[duplicated].iloc[0]
        return f"{row['model']} {row['edge']} at {row['begin']:g} s appears twice"
    periods = math.ceil(horizon / base - 1e-9)
    edges = set(df["edge"])
    for model in models:
        rows = df[df["model"] == model]
        if len(rows) != periods * len(edges) or set(rows["edge"]) != edges:
            return (f"model {model} has {len(rows)} rows, not one per edge and {base:g}-s interval "
                    f"({len(edges)} x {periods}): the file is incomplete")
    expected_begin = np.floor(df["begin"] / base + 1e-9) * base
    if (np.abs(df["begin"] - expected_begin) > 1e-6).any() or (df["begin"] >= horizon).any() \
            or (np.abs(df["end"] - np.minimum(df["begin"] + base, horizon)) > 1e-6).any():
        return f"an interval is not one of the run's {base:g}-s periods up to {horizon:g} s"
    area = (df["end"] - df["begin"]) * df["length"]
    recomputed = df["sampled_seconds"] / area.where(area > 0) * 1000.0
    off = np.abs(recomputed - df["density"]) > 1e-3 * np.maximum(1.0, recomputed)
    if off.any():
        row = df[off].iloc[0]
        return (f"{row['model']} {row['edge']} at {row['begin']:g} s: density {row['density']:g} does not match "
                "sampled_seconds / (period * length)")
    return None
