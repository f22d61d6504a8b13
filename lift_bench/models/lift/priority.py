"""Right of way at a junction: which movements yield, to which, and when, read once from the
net's ``<request>`` rows (their ``response``: the links a link must let go first) and each
connection's state; and the capacity a yielding stream has (Harders' formula, the gate
LIFT builds on it).

A movement yields when SUMO makes it yield: at a junction without a signal, a minor link
(``m``), one of equal rank (``=``, right before left) or a stop (``s``, ``w``: it stops
first); at a signal, in the times its state is a permissive green ``g``. It yields to the
movements whose connections its own must let go first (``response``), but for those from
its own link (one queue, first in first out, orders them already). A zipper (``Z``) and a
major link (``M``) yield to nobody here: LIFT's merge, first come first served, is a zipper.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from .signals import Signal

# LIFT's gap rules (a preset's ``rule``): the lag rule, and two gates of a capacity against the
# foes' averaged flow, Harders' formula's or a measured curve's
RULE_NAMES = {"lag": "lag rule", "harders": "Harders gate", "curve": "curve gate"}
GATES = ("harders", "curve")
MINOR = set("m=sw")  # unsignalized connection states that yield
STOP = set("sw")  # ... and that stop first
DIRECTIONS = {"s": "straight", "l": "left", "L": "left", "t": "uturn", "r": "right", "R": "right"}


def gap_kind(direction: str, signalized: bool) -> str:
    """The gap-acceptance parameters' key of a yielding movement: at a signal's permissive
    green ``g`` a turn's (``permissive``) or a turnaround's (``permissive_uturn``: it stands
    in the junction for a gap in the opposite stream), at a minor link its direction
    (``uturn`` for a turnaround, which yields to the major road's turns into its exit)."""
    if signalized:
        return "permissive_uturn" if direction == "uturn" else "permissive"
    return direction


@dataclass(frozen=True, slots=True)
class Yield:
    """How one movement yields: its direction (a minor link's gap-acceptance parameters'
    key, ``kind``), the movements it lets go first (LIFT's (from link, to link) keys), the windows of its signal
    in which it does (None: always: a minor link, or a signal whose every phase is its
    permissive green), whether it stops first and whether it is at a signal."""

    direction: str
    foes: tuple[tuple[str, str], ...]
    permissive: Signal | None = None
    stop: bool = False
    signalized: bool = False

    @property
    def kind(self) -> str:
        """Its gap-acceptance parameters' key (``gap_kind``)."""
        return gap_kind(self.direction, self.signalized)

    def at(self, t: float) -> bool:
        """Whether the movement yields at time ``t``."""
        return self.permissive is None or self.permissive.is_green(t)


def link_indexes(node) -> dict:
    """Each connection through ``node`` -> its index in the junction's request rows (SUMO's
    order: by incoming lane, then the lane's connections, walking areas left out; sumolib's
    ``Node.getLinkIndex`` for every connection at once)."""
    index, out = 0, {}
    for lane_id in node._incLanes:
        edge_id, _, lane = lane_id.rpartition("_")
        edges = [e for e in node.getIncoming() if e.getID() == edge_id]
        if not edges or not lane.isdigit():
            continue
        for conn in edges[0].getLane(int(lane)).getOutgoing():
            source, target = conn.getFromLane().getEdge().getFunction(), conn.getToLane().getEdge().getFunction()
            if target == "walkingarea" or (source == "walkingarea" and target != "crossing"):
                continue
            out[conn] = index
            index += 1
    return out


def prohibitors(node, indexes: dict, conn) -> list:
    """The connections ``conn`` must let go first at ``node`` (its response row)."""
    own = indexes.get(conn)
    row = node._prohibits.get(own) if own is not None else None
    if not row:
        return []
    return [other for other, j in indexes.items() if j < len(row) and row[-(j + 1)] == "1"]


def harders(major: float, critical_gap: float, follow_up: float) -> float:
    """Harders' capacity (veh/s) of a minor stream against a random major flow (veh/s): gaps
    of at least ``critical_gap``, one vehicle more every ``follow_up``."""
    if major <= 1e-12:
        return 1.0 / follow_up
    return major * math.exp(-major * critical_gap) / -math.expm1(-major * follow_up)


def lane_capacity(critical_gap: float, follow_up: float, curve=()):
    """A yielding lane's capacity (veh/s) as a function of its foes' flow (veh/s): the
    ``curve`` ((major flows, capacities), veh/s, rising flows, capacities never rising;
    linear between its points and held beyond them, as ``np.interp`` computes it, to the
    last bit) where there is one, else Harders' formula. LIFT's gates and lwr's yielding
    movements both take it."""
    if not len(curve):
        return lambda major: harders(major, critical_gap, follow_up)
    flows, capacities = (tuple(float(v) for v in side) for side in curve)

    def capacity(major: float) -> float:
        k = bisect.bisect_right(flows, major)
        if k == 0:
            return capacities[0]
        if k == len(flows):
            return capacities[-1]
        slope = (capacities[k] - capacities[k - 1]) / (flows[k] - flows[k - 1])
        return slope * (major - flows[k - 1]) + capacities[k - 1]

    return capacity


def gate_time(previous: float, foes, lanes: int, per_lane, window: float, t: float) -> float:
    """The gate: the first time s >= ``t`` at which s - ``previous`` is at least the headway
    of ``lanes`` times a lane's capacity ``per_lane`` (``lane_capacity``) against the foes' flow at
    s, each foe (rate veh/s, at time) an exponential average over ``window`` that only
    decays after its time. The flow only decays between foe crossings (each reschedules the
    head) and the capacity never rises with the flow, so the headway only shrinks with s:
    the time is bracketed by doubling steps of the window (a heavy flow's headway can be
    astronomically long until it has decayed), then found by bisection, to a microsecond."""

    def late(s: float) -> bool:  # s falls short of the headway
        major = sum(rate * math.exp(-max(0.0, s - at) / window) for rate, at in foes)
        capacity = lanes * per_lane(major)
        return capacity <= 0.0 or s - previous < 1.0 / capacity - 1e-9

    if not late(t):
        return t
    low, step = t, window
    high = t + step
    while late(high):  # the flow falls by e^-(step / window) per step: a few dozen at most
        low, step = high, 2.0 * step
        high = t + step
    while high - low > 1e-6:
        mid = 0.5 * (low + high)
        if not low < mid < high:  # the floats between them are exhausted
            break
        if late(mid):
            low = mid
        else:
            high = mid
    return high
