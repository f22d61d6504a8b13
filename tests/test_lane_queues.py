"""LIFT's lane queues (``lane_queues``): a turn that leaves from some of a link's lanes queues
in them, with their share of the link's storage; vehicles held there are passed on the other
lanes, at a red of their own too; on the link before, a held vehicle waits in the lanes that
lead there while they are within SUMO's strategic look-ahead. Networks built with netconvert."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lift_bench.calibration.junctions import link_states
from lift_bench.calibration.network_preset import lane_queues
from lift_bench.models.lift import Departure, Engine, read_network

from .lift_nets import turn_lane_net

L_EFF, TAU_F, TAU_J, REACTION = 7.5, 1.67, 1.0, 1.0
GAPS = {"permissive": (6.3, 2.5, 0.0, "lag", 0.0, ())}
SPEED = 13.89
HORIZON = 400.0


def _network(folder: Path, green: set, permissive: set = frozenset()):
    """U (100 m) -> S (200 m), three lanes each, into signal C (``turn_lane_net``): its left
    from lane 2 only; ``green``/``permissive``: C's one phase."""
    state = link_states(turn_lane_net(folder / "probe", 3, upstream=100.0), green, permissive)
    return read_network(turn_lane_net(folder / "net", 3, state, upstream=100.0), L_EFF, TAU_J, 0.0)


LEFTS, STRAIGHTS = 40, 20


def _held_left_turns(folder: Path, **rules):
    """Forty left turners onto U, one a second, then twenty straight-on vehicles; the left is
    a permissive green against N's stream, a vehicle every 2 s for the whole run, so no left
    turner ever finds its 6.3 s gap. (vehicles on S at the end, by kind; straight-on vehicles
    that crossed C; S's storage)"""
    net = _network(folder, {("N", "Sout"), ("S", "Nout")}, {("S", "Wout")})
    majors = [Departure(f"N{k}", 2.0 * k, ("N", "Sout")) for k in range(200)]
    lefts = [Departure(f"L{k}", float(k), ("U", "S", "Wout")) for k in range(LEFTS)]
    straights = [Departure(f"S{k}", float(LEFTS + k), ("U", "S", "Nout")) for k in range(STRAIGHTS)]
    result = Engine(net, majors + lefts + straights, TAU_F, REACTION, 0.0, gaps=GAPS, **rules).run(400.0)
    first_left, first_straight = len(majors), len(majors) + LEFTS
    on_s = [v.vehicle for v in result.visits["S"] if v.exit is None]
    lefts_on_s = sum(1 for v in on_s if first_left <= v < first_straight)
    crossed = sum(1 for v in result.visits["S"] if v.vehicle >= first_straight and v.exit is not None)
    return lefts_on_s, crossed, net.links["S"].storage


def test_a_turns_queue_has_its_own_lanes_share_of_the_room_and_others_pass_it(tmp_path):
    """Pooled, S stores every left turner (its three lanes hold 80); with lane queues the
    left's one lane of three holds S's storage / 3 of them, floor(S / 3) as the receiving
    condition counts (hand computed from S's storage), and the rest wait on U in the left
    lane (S is within the look-ahead: 200 m < 20 s x 13.89 m/s + 15 m), so the straight-on
    vehicles pass them there, as they pass the held ones on S. With a look-ahead of 0 a
    held vehicle on U waits in every lane (S is longer than two vehicle lengths): U is one
    queue again and holds the straight-on vehicles behind it."""
    pooled, crossed_pooled, storage = _held_left_turns(tmp_path / "pooled")
    assert storage == pytest.approx(3 * 200.0 / L_EFF, rel=0.05)
    assert pooled == LEFTS and crossed_pooled == STRAIGHTS
    own, crossed_own, _ = _held_left_turns(tmp_path / "lanes", lane_queues=True)
    assert own == math.floor(storage / 3 + 1e-9) and own < LEFTS
    assert crossed_own == STRAIGHTS
    _, crossed_blind, _ = _held_left_turns(tmp_path / "blind", lane_queues=True, lane_lookahead=0.0)
    assert crossed_blind == 0


def test_a_vehicle_held_at_a_red_of_its_own_is_passed_with_lane_queues(tmp_path):
    """The left is red for good, the straight on green: a left turner at the head of S holds
    the straight-on vehicle behind it when the lanes are pooled (LIFT's one queue per link),
    and with lane queues the straight one crosses at its own free-flow time, on its lane."""
    net = _network(tmp_path, {("N", "Sout"), ("S", "Nout")})
    departures = [Departure("left", 0.0, ("S", "Wout")), Departure("straight", 1.0, ("S", "Nout"))]
    free = net.links["S"].length / SPEED
    for rules, held in (({}, True), ({"lane_queues": True}, False)):
        result = Engine(net, departures, TAU_F, REACTION, 0.0, **rules).run(120.0)
        exits = {v.vehicle: v.exit for v in result.visits["S"]}
        assert exits[0] is None  # never green
        if held:
            assert exits[1] is None
        else:
            assert exits[1] == pytest.approx(1.0 + free, abs=0.01)


def test_a_vehicle_whose_own_red_lasts_as_long_does_not_take_a_held_heads_place(tmp_path):
    """Both movements red for the first 40 s, then both green: the straight-on vehicle
    behind the left turner could not leave before it, so it does not pass it; the turner,
    first at the line, crosses first at the onset (passed, the straight one would)."""
    green = link_states(turn_lane_net(tmp_path / "probe", 3), {("N", "Sout"), ("S", "Nout"), ("S", "Wout")})
    red = "r" * len(green)
    net = read_network(turn_lane_net(tmp_path / "net", 3, [(40.0, red), (200.0, green)]), L_EFF, TAU_J, 0.0)
    departures = [Departure("left", 0.0, ("S", "Wout")), Departure("straight", 1.0, ("S", "Nout"))]
    result = Engine(net, departures, TAU_F, REACTION, 0.0, lane_queues=True).run(120.0)
    exits = {v.vehicle: v.exit for v in result.visits["S"]}
    assert 40.0 < exits[0] < exits[1]


@pytest.mark.parametrize("lane_change,expected", [
    ({}, (10.0, 2.0)),
    ({"lcStrategic": 0.5, "lcLookaheadLeft": 3.0}, (5.0, 3.0)),
    ({"lcStrategic": -1.0}, (0.0, 2.0)),
])
def test_calibrate_takes_the_look_ahead_from_micros_lane_change_parameters(lane_change, expected):
    """SUMO's LC2013 looks 10 s x lcStrategic ahead, lcLookaheadLeft times that leftwards;
    lcStrategic < 0 turns strategic changes off, leaving the two vehicle lengths."""
    params = lane_queues(lane_change)
    assert params["lane_queues"] is True
    assert (params["lane_lookahead"], params["lookahead_left"]) == expected


@pytest.fixture(scope="module")
def signalled(tmp_path_factory):
    """The approach at a two-phase signal: S's straight (and N's) green 30 s, then S's left
    green 20 s (protected)."""
    root = tmp_path_factory.mktemp("lanes")
    probe = turn_lane_net(root / "probe", 3, upstream=100.0)
    straight = link_states(probe, {("N", "Sout"), ("S", "Nout")})
    left = link_states(probe, {("S", "Wout")})
    return read_network(turn_lane_net(root / "net", 3, [(30.0, straight), (20.0, left)], upstream=100.0),
                        L_EFF, TAU_J, 0.0)


# left turners weighted up, so that their lane fills
ROUTES = [("U", "S", "Wout")] * 3 + [("U", "S", "Nout"), ("S", "Wout"), ("S", "Wout"), ("S", "Nout"), ("N", "Sout")]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tau_f=st.floats(1.0, 2.5), reaction=st.floats(0.0, 2.0), dt=st.sampled_from([0.0, 0.25, 1.0]),
       lookahead=st.floats(0.0, 20.0),
       trips=st.lists(st.tuples(st.integers(0, len(ROUTES) - 1), st.floats(0.0, 250.0)), min_size=1, max_size=200))
def test_lane_queue_invariants(signalled, tau_f, reaction, dt, lookahead, trips):
    """With lane queues, whatever the demand: every vehicle is accounted for, none crosses
    at a red, the left turners on S never outnumber what its left lane stores (floor(S / 3)
    at every entry), they leave S in the order they entered it (they share their one
    lane), and the same input gives the same run."""
    deps = [Departure(f"v{i}", round(t, 2), ROUTES[r]) for i, (r, t) in enumerate(trips)]

    def run():
        return Engine(signalled, deps, tau_f, reaction, dt, lane_queues=True, lane_lookahead=lookahead).run(HORIZON)

    result = run()
    visits = result.visits["S"]
    lefts = [v for v in visits if deps[v.vehicle].route[v.leg + 1] == "Wout"]
    fit = math.floor(signalled.links["S"].storage / 3 + 1e-9)
    for v in lefts:
        on = sum(1 for u in lefts if u.entry_seq < v.entry_seq and (u.exit_seq is None or u.exit_seq > v.entry_seq))
        assert on + 1 <= fit
    exited = [v for v in lefts if v.exit is not None]
    assert [v.exit_seq for v in exited] == sorted(v.exit_seq for v in exited) and exited == lefts[:len(exited)]
    for (a, b), movement in signalled.movements.items():
        for v in result.visits[a]:
            route = deps[v.vehicle].route
            if movement.signal is not None and v.exit is not None and route[v.leg + 1:v.leg + 2] == (b,):
                assert movement.signal.is_green(v.exit), (a, b, v.exit)
    departed = [d for d in deps if d.depart <= HORIZON]
    arrived = sum(1 for a in result.arrived if a is not None)
    on_network = sum(1 for e, a in zip(result.entered, result.arrived) if e is not None and a is None)
    waiting = sum(1 for d, e in zip(deps, result.entered) if e is None and d.depart <= HORIZON)
    assert len(departed) == arrived + on_network + waiting
    assert on_network == sum(1 for vs in result.visits.values() for v in vs if v.exit is None)
    assert run() == result
