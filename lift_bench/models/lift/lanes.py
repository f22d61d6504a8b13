"""Which lanes of its links a LIFT vehicle uses, and the rooms of some of a link's lanes
(``lane_queues``; docs/models/junctions.md): pure functions of a route's links and
movements, run once per distinct route when the engine is built."""

from __future__ import annotations

from dataclasses import dataclass

from .state import INF, LaneRoom


@dataclass(frozen=True)
class LaneRule:
    queues: bool  # ``lane_queues``: a turn queues in its own lanes; False: only its movement's lanes, pooled room
    lookahead: float  # s at the link's speed (SUMO's 10 s x lcStrategic)
    left: float  # the look-ahead's factor leftwards (lcLookaheadLeft)
    effective_length: float  # l_eff (m)


def route_lanes(links: list, turns: list, rule: LaneRule, ahead_at_speed: bool) -> tuple:
    """Per leg of a route (its Links and the Turns off each), the lanes of its link the
    vehicle uses (empty: any), and an empty set after the last: those its movement leaves
    from, where that is not every lane.

    With ``rule.queues``, also the lanes leading into those on the links before, as far as
    SUMO's strategic lane change (LC2013) looks ahead: laDist = 10 s x lcStrategic x the
    vehicle's look-ahead speed (lcLookaheadLeft times that leftwards) + 2 l_eff before the
    stop line that needs them. A vehicle arrives at speed, so it waits in those lanes when
    held (``ahead_at_speed``: at the link's speed, for passing). But a queued vehicle's
    look-ahead speed decays towards its own, so the lanes it must use, which decide its room
    (``LaneRoom``) and the lanes it may pass a held vehicle on, reach only the two lengths:
    across stubs. (Room and passing bound at the free speed's laDist gridlocked a two-lane
    netgenerate grid that micro runs through: docs/findings.md.) A merged chain of short
    edges passes no lanes on (its lanes are its edges'). Where a movement's own lanes and
    those its route needs further on meet, the vehicle uses both; where they do not, its
    movement's."""
    sets = [frozenset()] * (len(links) + 1)
    # the lanes needed on the next link, and how far ahead of its upstream end the stop line
    # that needs them is
    need, ahead = frozenset(), INF
    for i in range(len(turns) - 1, -1, -1):
        link, turn = links[i], turns[i]
        lanes, carried = turn.from_lanes, False
        if need:
            into = frozenset(f for f, t in turn.lane_map if t in need)
            reach = 2.0 * rule.effective_length
            if ahead_at_speed:
                rightwards = min(link.spec.car_lanes, default=0) in into
                reach += rule.lookahead * (1.0 if rightwards else rule.left) * link.spec.speed
            if lanes:
                lanes = lanes & into or lanes
            elif turn.internal_length + ahead <= reach:
                lanes, carried = into, True
        if len(lanes) >= link.lanes:
            lanes = frozenset()
        sets[i] = lanes
        if not rule.queues or not lanes or len(link.spec.edges) > 1:
            need, ahead = frozenset(), INF
        else:
            need, ahead = lanes, (ahead + turn.internal_length if carried else 0.0) + link.spec.length
    return tuple(sets)


def lane_rooms(routes: dict, tau_f: float) -> dict:
    """Per route (route -> (its Links, ending in None; the lanes it must use on each)), per
    leg, the LaneRooms its vehicles count in: a link has one for every set of lanes some
    route must use on it, and a vehicle counts in each that holds its own set (all vehicles
    bound for lanes {1, 2} count in {1, 2}'s room, those for {2} in {2}'s too)."""
    wanted: dict = {}
    for route_links, lanes in routes.values():
        for link, keep in zip(route_links, lanes):
            if link is not None and keep:
                wanted.setdefault(link, set()).add(keep)
    rooms = {link: [LaneRoom(link.storage * len(keep) / link.lanes, tau_f / len(keep), link.space_tt, keep)
                    for keep in sorted(sets, key=sorted)] for link, sets in wanted.items()}
    out, shared = {}, {}
    for route, (route_links, lanes) in routes.items():
        legs = tuple(() if link is None or not keep else tuple(r for r in rooms[link] if keep <= r.lanes)
                     for link, keep in zip(route_links, lanes))
        out[route] = shared.setdefault(legs, legs)
    return out


def masks(sets: tuple, shared: dict) -> tuple:
    """Lane sets as bit masks (bit i: lane i; 0: any lane), one tuple per distinct route's sets."""
    out = tuple(sum(1 << lane for lane in lanes) for lanes in sets)
    return shared.setdefault(out, out)
