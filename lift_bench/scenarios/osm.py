"""Scenario kind ``osm``: an OpenStreetMap file imported with netconvert, and its demand.

The import is pinned, so that one file always gives one network (``NETCONVERT_OPTIONS``):
cars only, the usual options for a city (geometry simplified, ramps, junction clusters and
signals guessed, joined signals), signals of the scenario's type (static by default).
Demand is seeded random trips (SUMO's ``randomTrips.py``, options from the YAML) or the
user's own route files; then everything goes through the ``sumo`` kind's path (duarouter,
the departures table), so every model drives the same vehicles.
"""

from __future__ import annotations

import gzip
import shutil
import subprocess
import sys
from pathlib import Path

from ..config import OsmFiles, Scenario
from ..errors import UserError
from ..sumo_tools import run_tool, strip_header, tool_script
from . import sumo
from .routes import RouteGroups

# netconvert's options for an OpenStreetMap city, as a user would set them (the SUMO
# documentation's recommendations for OSM imports), for passenger cars only
NETCONVERT_OPTIONS = (
    "--geometry.remove", "true",
    "--ramps.guess", "true",
    "--junctions.join", "true",
    "--tls.guess-signals", "true",
    "--tls.discard-simple", "true",
    "--tls.join", "true",
    "--keep-edges.by-vclass", "passenger",
    "--remove-edges.isolated", "true",
)


def build(scenario: Scenario, folder: Path) -> RouteGroups:
    """Import the OSM file into ``folder/<name>.net.xml`` and write its demand."""
    files: OsmFiles = scenario.layout
    net = import_network(files.osm, folder / f"{scenario.name}.net.xml", files.signals, scenario.source)
    inputs = folder / sumo.INPUTS
    inputs.mkdir()
    if files.routes:
        groups = sumo.input_groups(files.routes, scenario.horizon)
        routes = [sumo.copy_input(p, inputs, f"routes{i}") for i, p in enumerate(files.routes)]
    else:
        groups = RouteGroups()
        routes = [random_trips(net, inputs / "trips.xml", files, scenario)]
    try:
        sumo.expand_routes(net, routes, [], folder / f"{scenario.name}.rou.xml", scenario.seed, 0.0, scenario.horizon)
    except UserError as exc:
        raise UserError(f"{scenario.source}: routes: {exc}") from None
    return groups


def import_network(osm: Path, net: Path, signals: str, source: str) -> Path:
    """netconvert the OSM file (gzipped or not: copied as plain XML beside the net first)."""
    plain = net.parent / "map.osm.xml"
    opener = gzip.open if osm.name.endswith(".gz") else open
    try:
        with opener(osm, "rb") as src, open(plain, "wb") as dst:
            shutil.copyfileobj(src, dst)
    except (OSError, EOFError) as exc:
        raise UserError(f"{source}: osm: {osm.name}: cannot read ({exc})") from None
    try:
        run_tool("netconvert", ["--osm-files", plain.name, *NETCONVERT_OPTIONS, "--tls.default-type", signals,
                                "--output-file", net.name], cwd=net.parent)
    except UserError as exc:
        raise UserError(f"{source}: osm: {osm.name}: {exc}") from None
    plain.unlink()
    strip_header(net)
    return sumo.check_net(net, osm.name)


def random_trips(net: Path, trips: Path, files: OsmFiles, scenario: Scenario) -> Path:
    """Seeded random trips with routes (``--validate``), from SUMO's ``randomTrips.py``."""
    t = files.trips
    end = scenario.horizon if t.end is None else min(t.end, scenario.horizon)
    if end <= t.begin:
        raise UserError(f"{scenario.source}: trips.begin: {t.begin:g} s is not before the horizon ({end:g} s)")
    args = [sys.executable, str(tool_script("randomTrips.py")), "--net-file", net.name, "--output-trip-file", str(trips.relative_to(net.parent)),
            "--route-file", "random.rou.xml", "--begin", f"{t.begin:g}", "--end", f"{end:g}",
            "--period", f"{t.period:g}", "--fringe-factor", f"{t.fringe_factor:g}",
            "--min-distance", f"{t.min_distance:g}", "--seed", str(scenario.seed), "--validate"]
    proc = subprocess.run(args, cwd=net.parent, capture_output=True, text=True)
    (net.parent / "random.rou.xml").unlink(missing_ok=True)
    if proc.returncode != 0 or not trips.is_file():
        lines = [ln for ln in (proc.stderr + proc.stdout).splitlines() if "rror" in ln]
        raise UserError(f"{scenario.source}: trips: randomTrips.py failed: "
                        f"{lines[0].strip() if lines else f'exit code {proc.returncode}'}")
    strip_header(trips)
    return trips
