"""``tripinfo.xml`` with one entry per departure, whichever model wrote it.

Every model's tripinfo holds every vehicle departing before the horizon: finished,
unfinished (arrival -1, duration so far, as SUMO's ``write-unfinished`` writes them) or
never inserted (depart -1). Our engines write it whole (``write_tripinfo``). SUMO's meso
leaves out vehicles still waiting for insertion at the end, so ``complete`` adds them.
"""

from __future__ import annotations

import csv
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr


@dataclass(frozen=True)
class Trip:
    """One vehicle's trip as tripinfo reports it (times in s; None: did not happen)."""

    id: str
    vtype: str
    depart: float  # scheduled departure
    inserted: float | None  # entered its first link
    arrived: float | None  # left its last link
    route_length: float
    waiting: float
    time_loss: float


def _line(trip: Trip, horizon: float) -> str:
    start = trip.inserted if trip.inserted is not None else -1.0
    delay = (trip.inserted if trip.inserted is not None else horizon) - trip.depart
    end = trip.arrived if trip.arrived is not None else horizon
    duration = end - trip.inserted if trip.inserted is not None else -1.0
    return (
        f'    <tripinfo id={quoteattr(trip.id)} depart="{start:.2f}" departDelay="{delay:.2f}" '
        f'arrival="{trip.arrived if trip.arrived is not None else -1.0:.2f}" duration="{duration:.2f}" '
        f'routeLength="{trip.route_length:.2f}" waitingTime="{trip.waiting:.2f}" '
        f'timeLoss="{trip.time_loss:.2f}" vType={quoteattr(trip.vtype)}/>'
    )


def write_tripinfo(path: Path, trips, horizon: float) -> None:
    """One ``<tripinfo>`` per trip departing before the horizon (``trips`` may be a
    generator: each line is written as it comes)."""
    with open(path, "w") as fh:
        fh.write('<?xml version="1.0" encoding="UTF-8"?>\n\n<tripinfos>\n')
        fh.writelines(_line(trip, horizon) + "\n" for trip in trips if trip.depart < horizon)
        fh.write("</tripinfos>\n")


def complete(path: Path, departures: Path, horizon: float) -> None:
    """Add a never-inserted entry for every departure of ``departures.csv`` before the
    horizon that SUMO's tripinfo at ``path`` does not hold."""
    written = {el.get("id") for _, el in ET.iterparse(path) if el.tag == "tripinfo"}
    with open(departures, newline="") as fh:
        missing = [Trip(row["id"], row["type"], float(row["depart"]), None, None, 0.0, 0.0, 0.0)
                   for row in csv.DictReader(fh) if row["id"] not in written]
    missing = [t for t in missing if t.depart < horizon]
    if not missing:
        return
    text = path.read_text()
    head, close, tail = text.rpartition("</tripinfos>")
    path.write_text(head + "\n".join(_line(t, horizon) for t in missing) + "\n" + close + tail)
