"""Where SUMO's binaries are, and running them with errors a user can act on.

SUMO comes from the ``eclipse-sumo`` wheel, so no system installation is needed.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import sumolib

from .errors import UserError

# SUMO writes "generated on <date> by ..." and its own option dump into every XML header;
# both change between identical builds, so the header comment is dropped.
_HEADER_COMMENT = re.compile(r"<!--.*?-->\s*", re.S)


def binary(name: str) -> str:
    """Path of a SUMO binary (``sumo``, ``netconvert``, ...) from the eclipse-sumo wheel."""
    return sumolib.checkBinary(name)


def tool_script(name: str) -> Path:
    """A script of SUMO's ``tools`` folder (``randomTrips.py``), from the eclipse-sumo wheel."""
    import sumo

    return Path(sumo.__file__).resolve().parent / "tools" / name


def sumo_version() -> str:
    out = subprocess.run([binary("sumo"), "--version"], capture_output=True, text=True, check=True)
    return out.stdout.splitlines()[0].strip()


def run_tool(name: str, args: list[str], cwd: Path) -> None:
    """Run a SUMO tool; a failure becomes a UserError carrying SUMO's first error line."""
    proc = subprocess.run([binary(name), *args], cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in (proc.stderr + proc.stdout).splitlines() if "rror" in ln]
        reason = lines[0].strip() if lines else f"exit code {proc.returncode}"
        raise UserError(f"{name} failed: {reason}")


def strip_header(path: Path) -> None:
    """Remove the leading comment SUMO writes (date, options) so rebuilds are byte-identical."""
    text = path.read_text()
    head, sep, rest = text.partition("?>")
    body = rest if sep else text
    stripped = _HEADER_COMMENT.sub("", body.lstrip(), count=1) if body.lstrip().startswith("<!--") else body
    path.write_text((head + sep + "\n" if sep else "") + stripped.lstrip())


# --- what of a network carries cars ------------------------------------------------------
# Every model drives road vehicles, so a network's sidewalks, bike lanes, footpaths and
# pedestrian areas (netconvert's --sidewalks.guess, any OSM import) are not part of it: they
# would count as lanes (doubling a link's storage and capacity) or as links no car can use.
# An edge no car may use but buses, coaches or taxis may (a bus-only street) is a road too,
# of those lanes: a user's demand may drive such vehicles there (Bologna's Acosta
# scenario routes buses and vClass "ignoring" cars over its bus-only edges).
ROAD_CLASS = "passenger"
SERVICE_CLASSES = ("bus", "coach", "taxi")  # public transport: an OSM city's delivery-only lanes stay out


def road_lane_indices(edge) -> tuple[int, ...]:
    """Indices of the lanes of a sumolib edge that the models drive: its car lanes, or, on an
    edge without any, the lanes buses, coaches or taxis may use."""
    lanes = edge.getLanes()
    cars = tuple(lane.getIndex() for lane in lanes if lane.allows(ROAD_CLASS))
    if cars:
        return cars
    return tuple(lane.getIndex() for lane in lanes if any(lane.allows(c) for c in SERVICE_CLASSES))


def road_lanes(edge) -> int:
    """Lanes of a sumolib edge that the models drive (``road_lane_indices``)."""
    return len(road_lane_indices(edge))


def road_edges(net) -> list:
    """Normal (not internal, crossing or walking-area) edges with at least one road lane."""
    return [e for e in net.getEdges(withInternal=False) if e.getFunction() == "" and road_lanes(e)]


def road_movements(edge) -> list:
    """(target edge, connections) for every road edge ``edge`` leads to, by target id, with
    only the connections between road lanes (``road_lane_indices``), and those a bus, coach
    or taxi may take into or out of an edge without car lanes (from a bus lane of a street
    with car lanes onto a bus-only one), or where no car may turn (TAVF Hamburg's buses turn
    left from a bus lane only)."""
    out = []
    own = set(road_lane_indices(edge))
    for target, connections in sorted(edge.getOutgoing().items(), key=lambda kv: kv[0].getID()):
        if target.getFunction() != "" or not road_lanes(target):
            continue
        into = set(road_lane_indices(target))
        cars = [c for c in connections if c.getFromLane().getIndex() in own and c.getToLane().getIndex() in into]
        if not cars or not _has_cars(edge) or not _has_cars(target):
            cars = [c for c in connections if c in cars
                    or any(c.getFromLane().allows(k) and c.getToLane().allows(k) for k in SERVICE_CLASSES)]
        if cars:
            out.append((target, cars))
    return out


def _has_cars(edge) -> bool:
    return any(lane.allows(ROAD_CLASS) for lane in edge.getLanes())


def internal_path(net, conn) -> tuple[float, float]:
    """Length and free travel time of the internal lane chain of a connection (0 if none;
    the net read with its internal edges)."""
    length = time = 0.0
    via = conn.getViaLaneID()
    while via:
        lane = net.getLane(via)
        length += lane.getLength()
        time += lane.getLength() / lane.getSpeed()
        nxt = [c.getViaLaneID() for c in lane.getOutgoing() if c.getViaLaneID()]
        via = nxt[0] if nxt else ""
    return length, time



def lane_queue_hazards(net) -> list[str]:
    """The internal lanes on which SUMO 1.28's meso with ``--meso-lane-queue`` crashes
    (SIGSEGV, docs/known-sumo-issues.md): an internal edge with more car lanes than the
    normal edge it is entered from, which netconvert makes where one lane fans out into
    several lanes of the next edge. Meso indexes the entering edge's lanes by the internal
    lane's index, past their end, once traffic backs up onto that junction. ``net`` read
    with its internal edges."""
    hazards = []
    for edge in net.getEdges(withInternal=True):
        if edge.getFunction() != "internal":
            continue
        origins = _entered_from(edge, set())
        if not origins:
            continue
        fewest = min(len(origin.getLanes()) for origin in origins)
        hazards += [lane.getID() for lane in edge.getLanes() if lane.getIndex() >= fewest and lane.allows(ROAD_CLASS)]
    return sorted(hazards)


def _entered_from(edge, seen: set) -> set:
    """The normal edges an internal edge is entered from (through internal junctions)."""
    out = set()
    for incoming in edge.getIncoming():
        if incoming.getID() in seen:
            continue
        seen.add(incoming.getID())
        out |= _entered_from(incoming, seen) if incoming.getFunction() == "internal" else {incoming}
    return out
