"""Edge time series: read SUMO edgeData, derive Edie's measures, aggregate to longer periods.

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
import xml.etree.ElementTree as ET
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


def read_edgedata(path: Path) -> pd.DataFrame:
    """Raw edgeData intervals: edge, begin, end, sampled_seconds, distance, entered, left.

    SUMO reports ``speed`` as distance / sampledSeconds, so distance = speed * sampledSeconds
    (written with 4 decimals by our runs). Edges absent from an interval had no vehicle.
    Counts are read as numbers, not integers: the fluid lwr model passes fractions of vehicles.
    """
    rows = []
    for _, interval in ET.iterparse(path, events=("end",)):
        if interval.tag != "interval":
            continue
        begin, end = float(interval.get("begin")), float(interval.get("end"))
        for edge in interval.iter("edge"):
            sampled = float(edge.get("sampledSeconds", 0.0))
            speed = float(edge.get("speed", 0.0))
            rows.append(
                (edge.get("id"), begin, end, sampled, speed * sampled,
                 float(edge.get("entered", 0)), float(edge.get("left", 0)))
            )
        interval.clear()
    return pd.DataFrame(rows, columns=["edge", "begin", "end", "sampled_seconds", "distance", "entered", "left"])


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


def aggregate(series: pd.DataFrame, period: float) -> pd.DataFrame:
    """Aggregate a tidy series to ``period`` seconds, a multiple of its own base period."""
    base = float((series["end"] - series["begin"]).max())
    if not (math.isfinite(period) and period >= base) or abs(period / base - round(period / base)) > 1e-9:
        raise UserError(f"--agg {period:g}: must be a positive multiple of the base period {base:g} s")
    df = series.copy()
    df["begin"] = np.floor(df["begin"] / period) * period
    keys = ["model", "edge", "begin"]
    agg = df.groupby(keys, sort=False).agg(
        end=("end", "max"), length=("length", "first"), lanes=("lanes", "first"),
        **{c: (c, "sum") for c in _SUMMED},
    ).reset_index()
    return with_edie_measures(agg)[COLUMNS]


def read_table(path: Path) -> pd.DataFrame:
    return pd.read_csv(path)


def write_table(df: pd.DataFrame, path: Path) -> None:
    df.to_csv(path, index=False, float_format="%.6g")
