"""The LIFT engine's state: the departures it is given, a vehicle's stay on a link
(``Visit``), a link as the engine drives it (its FIFO queue, headway clocks and the exits
its room depends on, with LTM's receiving condition, ``Link.entry_supply``), the room of
some of a link's lanes (``LaneRoom``), a movement as the engine drives it (``Turn``) and
what a run returns. No events here: ``engine`` moves
these.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from .network import LinkSpec

INF = math.inf
EPS = 1e-9  # float tolerance on times (s)


@dataclass(frozen=True)
class Departure:
    id: str
    depart: float
    route: tuple[str, ...]
    vtype: str = "DEFAULT_VEHTYPE"  # only reported (tripinfo): the engine has one vehicle size
    standing: bool = False  # departs from a standstill (departSpeed 0)
    speed_factor: float = 1.0  # its desired speed over the speed limit (SUMO's speedFactor)


@dataclass(slots=True)
class Visit:
    """One vehicle's stay on one link (times in s; ``exit`` None while still on the link).

    ``entry`` is the step at which the vehicle was stored on the link (its stop-line crossing
    upstream, or its admission from the demand queue), ``entry_due`` the exact time its supply
    allowed it; ``arrive`` when it physically reaches the link's upstream end (after the
    internal lane), ``ready`` when it would reach the stop line at free speed, both counted
    from ``entry_due``. ``exit`` is the step at which it crossed the stop line, ``exit_due``
    the exact time its supply allowed it (equal to the steps when dt = 0). ``entry_seq``/``exit_seq`` order
    simultaneous events as the engine did. ``rear``: how long after its exit its rear is still
    on the link (0: counted as a point; ``Engine``'s ``rear_length``).
    """

    vehicle: int
    leg: int
    entry: float
    entry_due: float
    arrive: float
    ready: float
    entry_seq: int
    exit: float | None = None
    exit_due: float | None = None
    exit_seq: int | None = None
    rear: float = 0.0


def entry_supply(self, delay: float = 0.0) -> float:
    """Earliest time the next vehicle may enter: headway since the last entry, and room.

    Room is LTM's receiving condition N_up(t) <= N_down(t - L/w) + S with the real-valued
    storage S (``LinkSpec.storage``): the m-th vehicle needs N_down to have reached
    x = m - S one space trip L/w earlier. N_down is the exit count, its k-th step spread
    over the exit headway before exit k (the flow that crosses the stop line at capacity
    just before it), so the (k - x) remaining part of that step is passed (k - x) * h
    before e_k; never before e_k itself, the exit that makes the room. Where S is an
    integer this is today's rule, e_k + L/w with k = m - S; a fractional S no longer
    rounds storage down, so a link at capacity passes n / tau_f whatever its length
    (q_c (L/v + L/w) = k_j L, which floor(k_j L) fails on short links).

    A vehicle that enters across a junction reaches the link's upstream end ``delay``
    (its movement's internal lane) after it crossed the stop line, and needs the space
    there only then. Counting the internal lane as travel time but not as room would
    cost capacity even in free flow (q_c (d + L/v + L/w) > k_j L): 2880 instead of 2951
    veh/h through the lane drop's 8.4 m merge lane before B, and 2 % on every corridor
    link behind a 15 m intersection.
    """
    earliest = self.prev_entry + self.headway
    x = self.entries + 1 - self.storage
    if x <= EPS:
        return earliest
    k = math.ceil(x - EPS)
    i = k - 1 - self.exits_dropped
    if i >= len(self.exit_times):
        return INF
    e_k = self.exit_times[i]
    gap = e_k - self.exit_times[i - 1] if i >= 1 else self.headway
    ramp = min(self.headway, gap) * (k - x)
    return max(earliest, e_k, e_k + self.space_tt - ramp - delay)


def count_entry(room) -> None:
    """Count an entry into ``room`` (a Link or a LaneRoom) and forget the exits no later
    entry's room can depend on (exit k - 1 of the next entry's k)."""
    room.entries += 1
    keep_from = math.ceil(room.entries + 1 - room.storage - EPS) - 1
    exit_times = room.exit_times
    while exit_times and room.exits_dropped + 1 < keep_from:
        exit_times.popleft()
        room.exits_dropped += 1


@dataclass(eq=False, slots=True)  # identity semantics: links go into sets
class Link:
    spec: LinkSpec
    headway: float  # tau_f / lanes: the minimum entry and exit headway
    queue: deque = field(default_factory=deque)  # Visits on the link, FIFO
    exit_times: deque = field(default_factory=deque)  # exact due times of the latest exits, oldest first
    exits_dropped: int = 0  # exits older than exit_times[0], no longer needed
    entries: int = 0
    demand: deque | tuple = ()  # vehicles whose route starts here, not yet in (a deque where there are any)
    visits: list = field(default_factory=list)  # every Visit, in entry order (none kept with an observer)
    prev_entry: float = -INF  # exact due time of the last entry: the headway clock
    prev_exit: float = -INF  # exact due time of the last exit
    prev_move: object = None  # the movement the last exit took (the leader of the next)
    carry: float = 0.0  # the movement headway the last exit was held to (0: it was not)
    discharged: int = 0  # exits since a head started from a stop at a red; 0: not in a start-up
    exit_version: int = 0
    entry_version: int = 0
    # the scheduled events, as pushed: (step, supply), None if none
    exit_key: tuple | None = None
    entry_key: tuple | None = None
    # the head's exit supply before its signal, in two parts: its own (free-flow arrival,
    # exit headway) and the room of its next link (-inf at its route's end); and the onset
    # of the green its scheduled exit falls in (-inf without a signal)
    exit_own: float = -INF
    exit_room: float = -INF
    exit_onset: float = -INF
    entry_room: float = -INF  # the link's entry supply when its demand was last scheduled
    head_next: "Link | None" = None  # the link the head goes to next (None: none, or no head)
    head_move: object = None  # the movement it takes there
    preds: tuple = ()  # the Links of spec.predecessors
    # the spec's fields the events read, held on the link itself: one object less to reach
    # per event (on a 15x15 grid, whose links no longer fit the cache, that is time)
    id: str = field(init=False)
    order: int = field(init=False)
    lanes: int = field(init=False)
    storage: float = field(init=False)
    space_tt: float = field(init=False)
    free_time: float = field(init=False)  # length / speed: from the upstream end to the stop line
    every: int = field(init=False)  # its car lanes as a bit mask (bit i: lane i)

    def __post_init__(self):
        spec = self.spec
        self.id, self.order, self.lanes = spec.id, spec.order, spec.lanes
        self.storage, self.space_tt, self.free_time = spec.storage, spec.space_tt, spec.length / spec.speed
        self.every = sum(1 << lane for lane in spec.car_lanes) or (1 << spec.lanes) - 1

    entry_supply = entry_supply  # LTM's receiving condition, the module's function (``LaneRoom`` shares it)


@dataclass(eq=False, slots=True)
class LaneRoom:
    """The room of some of a link's lanes for the vehicles that keep to them (their movement
    leaves from those lanes, or from a stub just downstream: the engine's ``lane_queues``):
    the same receiving condition as the link's, on those lanes' share of its storage,
    counting only those vehicles. A vehicle that may use any lane counts in the link's room
    alone. Micro's queue for a left turn from one lane of three fills that lane and spills
    back while the other two stay empty; pooled, it would store three lanes' worth."""

    storage: float
    headway: float  # tau_f / its lanes
    space_tt: float
    lanes: frozenset  # their indices
    exit_times: deque = field(default_factory=deque)
    exits_dropped: int = 0
    entries: int = 0
    prev_entry: float = -INF

    entry_supply = entry_supply


@dataclass(eq=False, slots=True)
class Turn:
    """A movement as the engine drives it: the network's, with its exit headway and, where it
    yields, its gap-acceptance parameters, the turns it lets go first, and, for those, when
    each last crossed and which yield to it."""

    internal_time: float
    signal: object
    turn: bool
    internal_length: float = 0.0  # m
    headway: float = 0.0  # its own minimum exit headway (s), its lanes counted; 0: the link's
    delay: float = 0.0  # the time yielding's approach costs on its own link (s)
    braking: tuple | None = None  # its speed changes (``Movement``), spread over a route's links
    accelerating: tuple | None = None
    right: object = None  # its ``priority.Yield`` (None: it does not yield)
    critical_gap: float = 0.0
    follow_up: float = 0.0  # per lane count already
    gate: bool = False  # a gate (``harders`` or ``curve``), not the lag rule
    capacity: object = None  # a gate's capacity per lane against its foes' flow (``priority.lane_capacity``)
    lag: float = 0.0  # least time after the last foe's crossing (s): the lag rule's critical gap, the gate's min_lag
    lanes: int = 1
    from_lanes: frozenset = frozenset()  # the lanes of its link it leaves from (empty: every lane)
    lane_map: frozenset = frozenset()  # (from lane, to lane) pairs of its connections
    foes: tuple = ()  # the Turns it yields to
    source: "Link | None" = None  # the link it leaves (as a foe: where its head stands)
    speed: float = INF  # its free speed over the stop line (m/s): its internal lane's or its link's, the slower
    last: float = -INF  # exact due time of its last crossing
    left_at: float = -INF  # the same, kept for every movement (``last`` only for those others yield to)
    rate: float = 0.0  # as a foe: its exponentially averaged flow (veh/s) at ``rate_time``
    rate_time: float = 0.0
    yielders: list = field(default_factory=list)  # (Link, Turn) of the turns that yield to it


@dataclass(frozen=True)
class LiftResult:
    departures: tuple[Departure, ...]
    visits: dict[str, list[Visit]]  # per link, every stay (empty lists when an observer took them)
    entered: list  # per vehicle: time it entered its first link, or None
    arrived: list  # per vehicle: time it left its last link, or None
    horizon: float
