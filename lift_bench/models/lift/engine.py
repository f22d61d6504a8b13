"""The LIFT event engine: links with FIFO queues and backward-travelling spaces.

No I/O: it takes a Network, departures and parameters, and returns what happened to every
vehicle on every link (``Visit`` records), or, with an ``observer``, hands each visit to it
as the vehicle leaves the link (and, at the end, those still on one) and keeps none, so
memory does not grow with the horizon. Like SimPy's ``Environment``, it keeps one heap of
(time, priority, key, sequence, event) and its semantics live in ``peek`` and ``step``.

Supplies are computed when the state that decides them changes, never polled: an exit or
entry reschedules only the heads whose supply it can move (the link's new head, a
downstream link's first vehicle, and the heads of predecessors bound for a link whose room
or headway changed; see ``_reschedule``), and a supply that comes out unchanged pushes
nothing. Superseded heap entries are skipped by a version number, so the cost grows with
the number of vehicle events, not with steps x links.
``tests/test_lift_oracle.py`` holds the engine to exit sequences recorded before it was made
fast.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque

from .kinematics import queue_start_spread, rear_clear_time
from .lanes import LaneRule, lane_rooms, masks
from .network import Network
from .priority import gate_time
from .routes import RouteBuilder
from .state import EPS, INF, LiftResult, Link, Turn, Visit, count_entry

EXIT, ENTRY = 0, 1  # priorities: in one step, every exit before any entry (Algorithm 1)
# how many vehicles may pass in turn while one head is scheduled (each passes a held one,
# and may itself be held and passed): a bound on the recursion, far above what a queue needs
PASS_DEPTH = 64
class Engine:
    """Discrete-time LIFT with step ``dt``; ``dt = 0`` runs the same rules as an exact
    continuous-time event model.

    An event due at time s (its supply) happens at the first step >= s: the vehicle crosses
    the stop line, and leaves its space behind, at that step, as in SUMO. The headway clocks
    (``prev_entry``/``prev_exit``) keep the exact due times, unlike Algorithm 1's
    ``prev_exit <- t``: otherwise every headway would be rounded up to the grid (1.67 s ->
    1.75 s at dt = 0.25, one vehicle less per 22 s green), and the step would change the
    model's capacity instead of only its time resolution.
    """

    def __init__(self, network: Network, departures, tau_f: float, reaction: float, dt: float, *,
                 tau_turn: float | None = None, startup_headways=(), signals_at_route_ends: bool = False,
                 observer=None, movement_speeds: bool = False, gaps: dict | None = None,
                 turn_startup: bool = False, accel: float | None = None, major_window: float = 60.0,
                 queue_starts: bool = False, rear_length: float = 0.0, stop_offset: float = 0.0,
                 recovery: float = 0.0, lane_queues: bool = False, lane_lookahead: float = 10.0,
                 lookahead_left: float = 2.0):
        self.network = network
        # a turn queues in its own lanes, with their share of the link's storage, and a vehicle
        # waits in the lanes its route needs within the look-ahead (``lanes``); off: pooled
        self.lane_queues = lane_queues
        # on a one-lane link, the share of its leader's excess headway a vehicle keeps
        # (``_movement_headway``; movement headways are 0 without ``movement_speeds``, so it
        # needs them); 0: only its leader's movement binds it
        self.recovery = recovery
        # a vehicle's length: it departs whole on its first link, and its rear stays on a link
        # after it crossed the stop line (``Visit.rear``), as SUMO counts it; 0: a point
        self.rear_length = rear_length
        self.stop_offset = stop_offset  # the first standing vehicle's front to the stop line (m)
        self.turn_startup = turn_startup
        self.accel = accel  # speed changes cost time (``Movement.delay``, a start from standing); None: free
        self.queue_starts = queue_starts and accel is not None  # a start at a red costs time after the line
        self.major_window = major_window  # a gate's averaging time (s)
        self.observer = observer  # exited(link id, visit) and close({link id: visits still on it})
        self.reaction = reaction
        self.dt = dt
        self.tau_turn = tau_turn
        self.startup_headways = tuple(startup_headways)
        self.signals_at_route_ends = signals_at_route_ends
        self.now = 0.0  # the step being processed
        self._passes = 0  # ``_pass`` calls under way: each new head may pass again, at most PASS_DEPTH deep
        self.links = {lid: Link(spec, tau_f / spec.lanes) for lid, spec in network.links.items()}
        self.departures = tuple(departures)
        # per vehicle, 1 / its speed factor, where any vehicle has one (None: all drive at the limit)
        self._slowness = ([1.0 / d.speed_factor for d in self.departures]
                          if any(d.speed_factor != 1.0 for d in self.departures) else None)
        self.entered: list = [None] * len(self.departures)
        self.arrived: list = [None] * len(self.departures)
        self._heap: list = []
        self._seq = itertools.count()
        for link in self.links.values():
            link.preds = tuple(self.links[p] for p in link.spec.predecessors)
        # per vehicle, the links of its route and the movement it takes off each (None after
        # the last); vehicles on one route share the tuples, and each route is checked once
        builder = RouteBuilder(network, self.links, reaction, dt, tau_f, movement_speeds, accel, gaps,
                               LaneRule(lane_queues, lane_lookahead, lookahead_left, network.effective_length))
        routes, moves = {}, {}
        for dep in self.departures:
            if dep.route not in routes:
                routes[dep.route] = builder.route(dep, moves)
        self._route_end_signals = {lid: signal.fitted(reaction, dt) for lid, signal in network.route_end_signals.items()}
        self._route_links = [routes[dep.route][0] for dep in self.departures]
        self._route_moves = [routes[dep.route][1] for dep in self.departures]
        self._route_delays = [routes[dep.route][2] for dep in self.departures]
        # per vehicle, on each link, the LaneRooms it counts in, and, as bit masks of lane
        # indices (0: any lane; ``lanes.route_lanes``), the lanes it must use and those it
        # waits in when held
        rooms = (lane_rooms({route: (r[0], r[3]) for route, r in routes.items()}, tau_f) if lane_queues
                 else {route: tuple(() for _ in r[0]) for route, r in routes.items()})
        self._route_rooms = [rooms[dep.route] for dep in self.departures]
        lane_masks, shared = {}, {}
        for route, (_, _, _, lanes, waits) in routes.items():
            lane_masks[route] = (masks(lanes, shared), masks(waits, shared))
        self._route_lanes = [lane_masks[dep.route][0] for dep in self.departures]
        self._route_waits = [lane_masks[dep.route][1] for dep in self.departures]
        for index, dep in sorted(enumerate(self.departures), key=lambda iv: (iv[1].depart, iv[0])):
            link = self.links[dep.route[0]]
            if not link.demand:
                link.demand = deque()
            link.demand.append(index)
        for link in self._ordered(self.links.values()):
            self._schedule_entry(link)

    # --- stepping: the two methods that define the semantics ---------------------------

    def peek(self) -> float:
        """Time of the next event (INF if none), discarding superseded heap entries."""
        while self._heap:
            time, priority, _, _, _, link, version = self._heap[0]
            current = link.exit_version if priority == EXIT else link.entry_version
            if version == current:
                return time
            heapq.heappop(self._heap)
        return INF

    def step(self) -> None:
        """Process the next event: an exit (head vehicle crosses the stop line, moves to its
        next link, leaves a space behind) or an entry (a departed vehicle is admitted to its
        first link). Events of one step run exits first, each group by earliest supply."""
        if self.peek() == INF:
            raise IndexError("no events left")
        self._pop()

    def _pop(self) -> None:
        """Process the heap's first entry, a current one (``peek`` discarded the others)."""
        time, priority, supply, _, _, link, _ = heapq.heappop(self._heap)
        self.now = time
        if priority == EXIT:
            self._exit(link, time, supply)
        else:
            self._admit(link, time, supply)

    def run(self, until: float, progress=None, report_every: float = 60.0) -> LiftResult:
        """Step until ``until``. Every event moves one vehicle (an admission, or an exit off
        one link of its route), so a run has at most 1 + len(route) events per vehicle:
        more would be a spin, an engine bug, and stops with an error instead of a hang."""
        next_report = report_every
        budget = sum(1 + len(dep.route) for dep in self.departures)
        while (t := self.peek()) <= until:
            if progress is not None and t >= next_report:
                progress(min(next_report, until))
                next_report += report_every
            budget -= 1
            if budget < 0:
                raise RuntimeError(f"LIFT engine: more events than vehicle moves by t = {self.now:g} s (a bug)")
            self._pop()  # ``peek`` found it current
        if progress is not None:
            progress(until)
        if self.observer is not None:
            self.observer.close({lid: link.queue for lid, link in self.links.items()})
        return LiftResult(
            self.departures, {lid: link.visits for lid, link in self.links.items()},
            self.entered, self.arrived, until,
        )

    # --- events -------------------------------------------------------------------------

    def _exit(self, link: Link, t: float, due: float) -> None:
        """The head crosses the stop line at step ``t`` (due at ``due``).

        Everything the model derives from the crossing (the headway clock, the space sent
        back, the arrival downstream) starts from the exact due time, so the step decides
        when an event is seen, never the model's capacity."""
        link.exit_key = None  # this event
        visit = link.queue.popleft()
        visit.exit, visit.exit_due, visit.exit_seq = t, due, next(self._seq)
        # the first of this green, from a stop at the red
        onset = link.exit_onset
        if self.recovery:  # what the next one keeps of this one's headway: only if it was held to it
            move = self._route_moves[visit.vehicle][visit.leg]
            held = due <= link.prev_exit + self._exit_headway(link, move) + EPS
            link.carry = self._movement_headway(link, move) if held else 0.0
        if visit.ready < onset and link.prev_exit < onset:
            link.discharged = 1
        elif link.discharged:
            link.discharged += 1
        link.prev_exit = due
        link.prev_move = self._route_moves[visit.vehicle][visit.leg]
        link.exit_times.append(due)
        for room in self._route_rooms[visit.vehicle][visit.leg]:
            room.exit_times.append(due)
        down = self._route_links[visit.vehicle][visit.leg + 1]
        if self.rear_length and down is not None:
            visit.rear = self._rear_time(link, visit.vehicle, link.prev_move)
        if self.observer is not None:
            self.observer.exited(link.id, visit)
        if down is not None:
            movement = self._route_moves[visit.vehicle][visit.leg]
            movement.left_at = due
            was_empty = not down.queue
            arrive, start = due + movement.internal_time, 0.0
            if self.queue_starts and link.discharged:  # the n-th of a start at a red: in the junction, then on down
                junction, start = queue_start_spread(movement.speed, self.accel, (link.discharged - 1) // link.lanes,
                                                     self.network.effective_length,
                                                     (movement.internal_length, down.spec.length))
                arrive += junction
            self._store(down, visit.vehicle, visit.leg + 1, t, due, arrive, start)
            self._reschedule((link, down) if was_empty else (link,), link, down)
            if movement.yielders:
                movement.last = due
                decay = math.exp(-max(0.0, due - movement.rate_time) / self.major_window)
                movement.rate, movement.rate_time = movement.rate * decay + 1.0 / self.major_window, due
                self._reschedule_yielders(movement, link)  # their gap is gone: later
        else:
            self.arrived[visit.vehicle] = t
            self._reschedule((link,), link, None)

    def _rear_time(self, link: Link, vehicle: int, movement: Turn) -> float:
        """How long the rear of ``vehicle``, crossing ``link``'s stop line onto ``movement``,
        stays on the link: its length at the movement's speed (its own desired speed's share),
        or, with ``accel``, for the n-th of a discharge from a standstill at the red, from the
        speed it reached over the n - 1 jam spacings (per lane) and the stop offset it stood
        behind the line. SUMO's edgeData counts a vehicle on an edge until its rear has left
        it (``sampledSeconds``: 20.72 s over a 300 m edge at 14.72 m/s, 305 m)."""
        speed = movement.speed if self._slowness is None else movement.speed / self._slowness[vehicle]
        distance = math.inf
        if self.accel is not None and link.discharged:
            distance = self.stop_offset + (link.discharged - 1) // link.lanes * self.network.effective_length
        return rear_clear_time(self.rear_length, speed, self.accel, distance)

    def _admit(self, link: Link, t: float, due: float) -> None:
        link.entry_key = None  # this event
        vehicle = link.demand.popleft()
        self.entered[vehicle] = t
        new_heads = () if link.queue else (link,)
        self._store(link, vehicle, 0, t, due, due)
        self._reschedule(new_heads, None, link)

    def _store(self, link: Link, vehicle: int, leg: int, t: float, due: float, arrive: float,
               start: float = 0.0) -> None:
        """Put ``vehicle`` on ``link`` (``start``: what its start from a queue upstream costs
        it on this link)."""
        free = link.free_time
        if leg == 0 and self.rear_length:  # inserted whole, its rear at the link's start (SUMO's departPos base)
            free = max(0.0, free - self.rear_length / link.spec.speed)
        ready = arrive + (free if self._slowness is None else free * self._slowness[vehicle]) + start
        if self.accel is not None:  # slower to the stop line: speed changes, a standing start
            ready += self._route_delays[vehicle][leg]
            if leg == 0 and self.departures[vehicle].standing:
                ready += link.spec.speed / (2.0 * self.accel)
        visit = Visit(vehicle, leg, t, due, arrive, ready, next(self._seq))
        link.queue.append(visit)
        if self.observer is None:
            link.visits.append(visit)
        link.prev_entry = due
        count_entry(link)
        for room in self._route_rooms[vehicle][leg]:
            room.prev_entry = due
            count_entry(room)

    # --- supplies -----------------------------------------------------------------------

    def _reschedule(self, new_heads: tuple, freed: Link | None, filled: Link | None) -> None:
        """Recompute the supplies an event can have moved, and nothing else.

        ``new_heads`` are links whose head changed (the one that exited, a downstream link
        that was empty): their exit supply is computed afresh. ``freed`` lost a vehicle over
        its stop line, so its room grew (its entry supply can only be earlier); ``filled``
        took one in, so its headway clock and room moved on (later). A head's supply
        depends only on its own link and the room of the link it goes to next, so of the
        other links only predecessors whose head is bound for ``freed`` or ``filled`` can
        change, and ``freed``/``filled``'s own demand (and, with ``lane_queues``, ``filled``'s
        head, if it waits in some lanes: the newcomer may pass it). Where room grew, only a
        head that waited for that room can move (``_room_bound``); where it shrank, the room is
        recomputed and the signal step only if the head's time before its signal moved.

        The order of recomputation is free: it only numbers heap entries, and of two
        entries with equal time, priority, supply and link one is always superseded."""
        for link in new_heads:
            self._schedule_exit(link)
        if freed is not None:
            for pred in freed.preds:
                if pred.head_next is freed and pred not in new_heads and pred.exit_room >= pred.exit_own:
                    self._refresh_exit(pred, freed)
            if freed.demand and freed.entry_room >= self.departures[freed.demand[0]].depart:
                self._schedule_entry(freed)
        if filled is not None:
            for pred in filled.preds:
                if pred.head_next is filled and pred not in new_heads:
                    self._refresh_exit(pred, filled)
            if filled.demand and filled is not freed:
                self._schedule_entry(filled)
            if self.lane_queues and filled not in new_heads and len(filled.queue) > 1:
                head = filled.queue[0]  # held in some lanes: the newcomer may pass it on another
                if self._route_waits[head.vehicle][head.leg]:
                    self._schedule_exit(filled)

    def _schedule_exit(self, link: Link) -> None:
        """Compute the exit supply of ``link``'s (new) head and schedule it."""
        if not link.queue:
            link.exit_own = link.exit_room = -INF
            link.head_next = link.head_move = None
            self._set_exit(link, None, None, INF)
            return
        head = link.queue[0]
        vehicle, leg = head.vehicle, head.leg
        link.head_move = movement = self._route_moves[vehicle][leg]
        link.head_next = self._route_links[vehicle][leg + 1]
        own = link.prev_exit + self._exit_headway(link, movement)
        link.exit_own = own = head.ready if head.ready >= own else own
        if movement is None:
            link.exit_room = -INF
            self._set_exit(link, head, None, own)
        else:
            link.exit_room = room = self._room(link.head_next, vehicle, leg + 1, movement.internal_time)
            if room > own + EPS and self._route_waits[vehicle][leg] and self._pass(link, head, room):
                return
            self._set_exit(link, head, movement, own if own >= room else room)
            if movement.yielders and movement.right is None and movement.signal is not None:
                self._reschedule_yielders(movement, link)  # a new head at the red they must let go first

    def _reschedule_yielders(self, movement: Turn, link: Link) -> None:
        """Schedule afresh the heads (off links other than ``link``) that yield to ``movement``."""
        for waiting, turn in movement.yielders:
            if waiting.head_move is turn and waiting is not link:
                self._schedule_exit(waiting)

    def _refresh_exit(self, link: Link, down: Link) -> None:
        """The room of ``down``, where ``link``'s head goes next, moved: reschedule the head
        if its time before the signal did."""
        movement, head = link.head_move, link.queue[0]
        room = self._room(down, head.vehicle, head.leg + 1, movement.internal_time)
        own, before = link.exit_own, link.exit_room
        link.exit_room = room
        if (own if own >= room else room) != (own if own >= before else before):
            self._set_exit(link, head, movement, own if own >= room else room)

    def _set_exit(self, link: Link, head, movement, t: float) -> None:
        """Schedule ``link``'s head (taking ``movement`` next) at the first allowed step at
        or after ``t``, its time before the signal, unless it is scheduled there already."""
        signal = None if head is None else self._exit_signal(link, movement)
        if signal is None or t == INF:
            due, supply, onset = self._due(t), t, -INF
        else:
            due, supply, onset = self._signal_step(link, signal, head.ready, t)
            # with lane queues, a head at a red of its own is passed on the other lanes too
            if (self.lane_queues and due > self._due(t) + EPS and self._route_waits[head.vehicle][head.leg]
                    and self._pass(link, head, due)):
                return
        if movement is not None and movement.right is not None and due != INF:
            free = due
            due, supply, onset = self._yield_step(link, head, movement, signal, due, supply, onset)
            if due > free + EPS and self._route_waits[head.vehicle][head.leg] and self._pass(link, head, due):
                return
        key = None if due == INF else (due if due >= self.now else self.now, supply)
        if key != link.exit_key:
            link.exit_key = key
            link.exit_onset = onset
            link.exit_version += 1
            if key is not None:
                heapq.heappush(self._heap, (key[0], EXIT, supply, link.order, next(self._seq), link,
                                            link.exit_version))

    def _signal_step(self, link: Link, signal, ready: float, t: float) -> tuple[float, float, float]:
        """(step at which the head may cross, its exact supply time, the onset of the green
        it crosses in) for a head at a signal whose time before the signal is ``t``.

        The step the vehicle moves at must itself be allowed (a due time late in a green
        can round up into the yellow): move on to the next allowed time until it is."""
        reaction = self.reaction if self.reaction <= signal.startup else signal.startup
        supply, on, off = signal.exit_window(t, ready, reaction)
        if supply == INF:  # a movement that is never green: the head waits for good
            return INF, INF, -INF
        for _ in range(100):
            due = self._due(supply)
            if on <= due < off:  # the step is in the same green: ``exit_window`` needs no search
                lower = on + reaction if ready < on else on
                allowed, next_on, next_off = (due if due >= lower else lower), on, off
            else:
                allowed, next_on, next_off = signal.exit_window(due, ready, reaction)
            if allowed <= due + EPS:
                return due, supply, on
            supply, on, off = allowed, next_on, next_off
        raise ValueError(f"link {link.spec.id}: no step of size {self.dt} falls in its green")

    def _yield_step(self, link: Link, head, movement: Turn, signal, due: float, supply: float,
                    onset: float) -> tuple[float, float, float]:
        """(step, supply, onset) of a head whose movement yields (``priority``): while it
        yields at its supply, it crosses only when none of the movements it lets go first has
        crossed in the last critical gap, and a follow-up time after its link's last exit (a
        stop sign: a start-up reaction after it reached the stop line, too); each later time
        is checked against the signal again. Gap acceptance with the lag to the last major
        vehicle: on Poisson major flows its capacity is Harders' formula. With a gate (rule
        ``harders`` or ``curve``) instead, it crosses a headway after its link's last exit, the
        headway of its capacity (Harders' or the curve's) against its foes' averaged flow then
        (``gate_time``), and at least its ``min_lag`` after the last foe's crossing (either
        rule's least time after a foe is ``Turn.lag``)."""
        for _ in range(50):
            if not movement.right.at(supply):
                return due, supply, onset
            # the follow-up counts from the link's last exit, or, where the movement has lanes of
            # its own that others may pass it on (``_pass``), from its own last exit
            previous = movement.left_at if movement.from_lanes else link.prev_exit
            if movement.gate:
                foes = [(foe.rate, foe.rate_time) for foe in movement.foes if foe.rate > 0.0]
                earliest = gate_time(previous, foes, movement.lanes, movement.capacity, self.major_window, supply)
            else:
                earliest = previous + movement.follow_up
            if movement.lag:
                for foe in movement.foes:
                    if foe.last + movement.lag > earliest:
                        earliest = foe.last + movement.lag
            if movement.right.stop and head.ready + self.reaction > earliest:
                earliest = head.ready + self.reaction
            if signal is not None:
                for foe in movement.foes:  # one the green released goes first, then a critical gap
                    released = self._released_foe(foe, supply) + movement.critical_gap
                    if released > earliest:
                        earliest = released
            if earliest <= supply + EPS:
                return due, supply, onset
            if signal is None:
                due, supply, onset = self._due(earliest), earliest, -INF
            else:
                due, supply, onset = self._signal_step(link, signal, head.ready, earliest)
            if due == INF:
                break
        return due, supply, onset

    def _pass(self, link: Link, head, due: float) -> bool:
        """Let a vehicle behind a head held at its movement (yielding, or waiting for room
        on its next link, at ``due``; with ``lane_queues`` at a red of its own too) go first:
        the first one behind it that does not yield, can leave from a lane it may use that
        neither the head nor any vehicle it passes waits in, and could leave before ``due``
        (its own headway and its next link's room, and with ``lane_queues`` its own signal);
        SUMO's would pass them on that lane. Then schedule the new head; the old one is the
        head again once it has gone. Only a vehicle that waits in some of its link's lanes
        holds (``lanes.route_lanes``), so a one-lane link stays one FIFO queue. Without
        ``lane_queues`` the search ends at the first vehicle whose lanes are free but which
        could not leave sooner either; with it, that one is held too, and the search goes on
        past it."""
        every = link.every
        blocked = self._route_waits[head.vehicle][head.leg]
        queue = link.queue
        for k in range(1, len(queue)):
            behind = queue[k]
            other = self._route_moves[behind.vehicle][behind.leg]
            own = self._route_lanes[behind.vehicle][behind.leg] or every
            if (other is None or other.right is None) and own & ~blocked:
                at = max(behind.ready, link.prev_exit + self._exit_headway(link, other))
                if other is not None:
                    down = self._route_links[behind.vehicle][behind.leg + 1]
                    at = max(at, self._room(down, behind.vehicle, behind.leg + 1, other.internal_time))
                    if self.lane_queues and other.signal is not None and at < due:
                        # at a red of its own too, it would only take the head's place there
                        at = self._signal_step(link, other.signal, behind.ready, at)[0]
                if at < due:
                    if self._passes >= PASS_DEPTH:
                        return False
                    del queue[k]
                    queue.appendleft(behind)
                    self._passes += 1
                    try:
                        self._schedule_exit(link)
                    finally:
                        self._passes -= 1
                    return True
                if not self.lane_queues:
                    return False
            blocked |= self._route_waits[behind.vehicle][behind.leg] or every
            if blocked & every == every:
                return False
        return False

    @staticmethod
    def _released_foe(foe: Turn, t: float) -> float:
        """The exit due time of ``foe``'s head if it stood at the red and its green, begun by
        ``t``, has let nobody cross yet (-inf otherwise). A yielding head at a green lets it
        go first and waits the critical gap after it, as if it had crossed: SUMO's permissive
        left turner waits for the opposite queue, which the lag rule, seeing only crossings
        that have happened, would let it beat at every onset."""
        link = foe.source
        if link.head_move is not foe or link.exit_key is None:
            return -INF
        onset = link.exit_onset
        if not -INF < onset <= t + EPS or link.queue[0].ready >= onset or link.prev_exit >= onset:
            return -INF
        return link.exit_key[1]

    def _exit_signal(self, link: Link, movement):
        """The signal the head obeys: its movement's; at the end of its route none (it
        leaves freely, as SUMO's vehicles arrive before the stop line), unless the scenario
        puts signals at route ends (the reference LIFT code does)."""
        if movement is not None:
            return movement.signal
        return self._route_end_signals.get(link.spec.id) if self.signals_at_route_ends else None

    def _exit_headway(self, link: Link, movement) -> float:
        """Minimum time after the previous exit: ``startup_headways`` for the 2nd, 3rd, ...
        vehicle of a discharge that started at a red (with ``turn_startup``, on a turn at
        least ``tau_turn``, as the authors' code has it), then tau_f (``tau_turn`` on a turning movement), each
        divided by the lanes; with ``movement_speeds``, at least the movement's own
        (``_movement_headway``: on a one-lane link also the vehicles' before it), start-up
        or not."""
        lanes = link.lanes
        turning = self.tau_turn is not None and movement is not None and movement.turn
        if 1 <= link.discharged <= len(self.startup_headways):
            headway = self.startup_headways[link.discharged - 1]
            if turning and self.turn_startup and headway < self.tau_turn:
                headway = self.tau_turn
            headway /= lanes
        elif turning:
            return self.tau_turn / lanes
        else:
            headway = link.headway
        movement_headway = self._movement_headway(link, movement)
        return movement_headway if movement_headway > headway else headway

    def _movement_headway(self, link: Link, movement) -> float:
        """The least headway the movements allow: its own and, on a one-lane link, its
        leader's (it cannot pass it: it reaches the line at that one's speed) and, with
        ``recovery``, that share of what the leader's exceeded its own (``Link.carry``: a
        slow turner's followers in a saturated discharge regain their speed over a few
        vehicles, not at once; on the built-in grid micro's straight followers keep 0.46 /
        0.33 / 0.14 / 0.07 s over their own headway at one to four vehicles behind a turner)."""
        own = movement.headway if movement is not None else 0.0
        if link.lanes != 1:
            return own
        headway = own
        leader = link.prev_move
        if leader is not None and leader.headway > headway:
            headway = leader.headway
        if self.recovery and link.carry > own:
            kept = own + self.recovery * (link.carry - own)
            if kept > headway:
                headway = kept
        return headway

    def _room(self, link: Link, vehicle: int, leg: int, delay: float) -> float:
        """When ``vehicle`` may enter ``link`` (its ``leg``): the link's receiving condition and
        that of every LaneRoom it counts in."""
        room = link.entry_supply(delay)
        for lanes in self._route_rooms[vehicle][leg]:
            supply = lanes.entry_supply(delay)
            if supply > room:
                room = supply
        return room

    def _due(self, supply: float) -> float:
        """The step at which an event due at ``supply`` happens: the first step at or after
        it (``supply`` itself if dt = 0).

        Supplies are not clamped to the time of the event that recomputes them: a change
        that lifts a constraint yields a time at or after its own due time anyway (room at or
        after the exit that made it, a new head's headway from that exit), and an event of
        the same step that is recomputed by an unrelated one must keep its exact due time,
        or the step would delay it (and every vehicle behind a saturated link) for good.
        Only the heap step is kept from going back to a step already processed."""
        if self.dt > 0 and supply != INF:
            return math.ceil(supply / self.dt - EPS) * self.dt
        return supply

    def _schedule_entry(self, link: Link) -> None:
        """Schedule the admission of the first vehicle of ``link``'s demand, unless it is
        scheduled there already."""
        if link.demand:
            link.entry_room = room = self._room(link, link.demand[0], 0, 0.0)
            depart = self.departures[link.demand[0]].depart
            supply = depart if depart >= room else room
            due = self._due(supply)
            key = None if due == INF else (due if due >= self.now else self.now, supply)
        else:
            key = None
        if key != link.entry_key:
            link.entry_key = key
            link.entry_version += 1
            if key is not None:
                heapq.heappush(self._heap, (key[0], ENTRY, key[1], link.order, next(self._seq), link,
                                            link.entry_version))

    @staticmethod
    def _ordered(links):
        return sorted(links, key=lambda link: link.spec.order)
