"""Deadlocks in a SUMO run: vehicles standing still at the horizon for longer than any
signal or queue holds them.

With teleporting off (as it must be in a benchmark of congestion), SUMO's micro model can
lock up at junctions on a real city: vehicles that wait for each other for good. Such a
vehicle is not congestion a mesoscopic model should reproduce, so every SUMO run writes
``standstills.csv`` (vehicle, edge, junction, since) of the vehicles that have stood still
for more than ``DEADLOCK`` seconds at the horizon, and the run's manifest, notes and report
say where and since when (``summary``); ``compare --until-gridlock`` keeps the metrics to
the time before the first of them stopped.
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path

STANDSTILLS = "standstills.csv"
STANDSTILL_COLUMNS = ["vehicle", "edge", "junction", "since"]
DEADLOCK = 300.0  # s: longer than any signal cycle or queue discharge keeps a vehicle standing
SHOWN = 5  # junctions named in a note


def read(path: Path) -> list[dict]:
    """The rows of a ``standstills.csv`` (none if the model wrote none)."""
    try:
        with open(path, newline="") as fh:
            return [dict(row, since=float(row["since"])) for row in csv.DictReader(fh)]
    except FileNotFoundError:
        return []


def summary(rows: list[dict]) -> dict | None:
    """vehicles, since_s (when the first of them stopped), and the counts per junction and
    per edge, most first; None if no vehicle stands still."""
    if not rows:
        return None
    junctions = Counter(r["junction"] for r in rows)
    edges = Counter(r["edge"] for r in rows)
    return {"vehicles": len(rows), "since_s": min(r["since"] for r in rows),
            "junctions": dict(junctions.most_common()), "edges": dict(edges.most_common())}


def note(model: str, record: dict) -> str:
    shown = ", ".join(f"{j} ({n})" for j, n in list(record["junctions"].items())[:SHOWN])
    more = f", and {len(record['junctions']) - SHOWN} more" if len(record["junctions"]) > SHOWN else ""
    return (f"{model}: {record['vehicles']} vehicle(s) stood still for more than {DEADLOCK:g} s at the horizon, "
            f"the first since {record['since_s']:g} s: a deadlock (teleporting is off), not congestion; at "
            f"junction(s) {shown}{more}. compare --until-gridlock keeps the metrics to the time before it")


def first_deadlock(gridlock: dict) -> float | None:
    """When the first vehicle of any model's deadlock stopped (None: no deadlock)."""
    times = [record["since_s"] for record in gridlock.values()]
    return min(times) if times else None
