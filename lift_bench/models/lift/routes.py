"""The engine's view of a network's routes, built once before a run: each movement a route
takes as a ``Turn`` (its signal fitted to the start-up reaction, its exit headway, how it
yields and to whom) and each distinct route as its Links, Turns, speed-change delays and
lanes (``lanes.route_lanes``). Pure set-up: ``engine`` moves what this builds."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import UserError
from .kinematics import route_delays
from .lanes import LaneRule, route_lanes
from .network import Network
from .priority import GATES, lane_capacity
from .state import Departure, Turn


@dataclass(frozen=True)
class RouteBuilder:
    """The parameters a route's Turns depend on, and the engine's Links they refer to."""

    network: Network
    links: dict  # link id -> the engine's Link
    reaction: float
    dt: float
    tau_f: float
    movement_speeds: bool
    accel: float | None  # speed changes cost time; None: free
    gaps: dict | None  # kind -> (critical gap, follow-up, approach delay, rule, least lag, curve); None: no yielding
    lane_rule: LaneRule

    def turn(self, key, cache: dict) -> Turn:
        """The network's movement as a Turn (built once per key, with its foes): a signal
        whose greens all are too short for the start-up reaction fitted to them
        (``Signal.fitted``); with ``movement_speeds`` its exit headway max(tau_f, its own
        FD's l_eff / v + tau_j at its internal lane's speed) over the lanes it leaves from;
        with ``gaps``, how it yields (and, with ``accel``, its approach delay)."""
        if key not in cache:
            movement = self.network.movements[key]
            signal = movement.signal.fitted(self.reaction, self.dt) if movement.signal is not None else None
            turn = cache[key] = Turn(movement.internal_time, signal, movement.turn, source=self.links[key[0]],
                                     internal_length=movement.internal_length)
            turn.speed = min(movement.speed, turn.source.spec.speed)
            if movement.lanes < turn.source.spec.lanes:
                turn.from_lanes = movement.from_lanes
            turn.lane_map = movement.lane_map
            if self.movement_speeds:
                turn.headway = max(self.tau_f, movement.headway) / movement.lanes
            if self.accel is not None:
                turn.braking, turn.accelerating = movement.braking, movement.accelerating
            right = movement.right
            if right is not None and self.gaps is not None:
                critical_gap, follow_up, approach, rule, min_lag, curve = self.gaps[right.kind]
                turn.right, turn.critical_gap, turn.gate, turn.lanes = right, critical_gap, rule in GATES, movement.lanes
                if turn.gate:
                    turn.capacity = lane_capacity(critical_gap, follow_up, curve if rule == "curve" else ())
                turn.lag = min_lag if turn.gate else critical_gap
                turn.follow_up = follow_up / movement.lanes
                if self.accel is not None:
                    turn.delay += approach
                turn.foes = tuple(self.turn(foe, cache) for foe in right.foes)
                for foe in turn.foes:
                    foe.yielders.append((turn.source, turn))
        return cache[key]

    def route(self, dep: Departure, cache: dict) -> tuple[tuple, tuple, tuple, tuple, tuple]:
        """(the links of ``dep``'s route, the Turns it takes off each), each ending in None,
        the time speed changes cost on each link (``kinematics.route_delays``), and the lanes
        of each it must use and waits in (``lanes.route_lanes``; the same without lane
        queues); an edge or a turn the network lacks is the user's error. (On a city every
        random trip has a route of its own: this runs once per vehicle, so it is one pass.)"""
        links, movements = self.links, self.network.movements
        route_links = []
        for lid in dep.route:
            link = links.get(lid)
            if link is None:
                raise UserError(f"vehicle {dep.id}: route edge {lid!r} is not in the network")
            route_links.append(link)
        turns = []
        for key in zip(dep.route, dep.route[1:]):
            turn = cache.get(key)
            if turn is None:
                if key not in movements:
                    raise UserError(f"vehicle {dep.id}: no connection from {key[0]} to {key[1]}")
                turn = self.turn(key, cache)
            turns.append(turn)
        lengths = [link.spec.length for link in route_links]
        must = route_lanes(route_links, turns, self.lane_rule, False)
        waits = route_lanes(route_links, turns, self.lane_rule, True) if self.lane_rule.queues else must
        return tuple(route_links) + (None,), tuple(turns) + (None,), route_delays(turns, lengths), must, waits
