"""Each LIFT rule against a number computed by hand (exact continuous time unless stated)."""

from __future__ import annotations

import math

import pytest

from lift_bench.models.lift import Departure, Engine, read_network
from lift_bench.models.lift.network import storage

from .lift_nets import chain_net, corridor_net, lift_network, tee_net

TAU_F, TAU_J, REACTION = 1.67, 1.0, 1.0
ALWAYS = [("G", 60)]


def exits(result, link):
    return [v.exit for v in result.visits[link] if v.exit is not None]


@pytest.fixture(scope="module")
def two_links(tmp_path_factory):
    """L1 -> J1 -> L2 (J1 is where the minor street joins); J1 main: green 0-22, yellow, red 25-60."""
    net = corridor_net(tmp_path_factory.mktemp("n"), 2, 60, ALWAYS, [("Gr", 22), ("yr", 3), ("rr", 35)])
    return lift_network(net)


@pytest.fixture(scope="module")
def red_then_green(tmp_path_factory):
    """L1 -> J1 -> L2; J1: red 0-30, green 30-52, yellow 52-55, red 55-60."""
    net = corridor_net(tmp_path_factory.mktemp("n"), 2, 60, ALWAYS, [("rr", 30), ("Gr", 22), ("yr", 3), ("rr", 5)])
    return lift_network(net)


@pytest.fixture(scope="module")
def spillback(tmp_path_factory):
    """L1 -> J1 (always green) -> L2 -> J2 (red 0-100, green 100-200) -> L3."""
    net = corridor_net(tmp_path_factory.mktemp("n"), 3, 200, [("r", 100), ("G", 100)], [("Gr", 200)], minor_junction=1)
    return lift_network(net)


def test_network_is_read_from_the_net(two_links):
    l1 = two_links.links["L1"]
    assert (l1.length, l1.lanes, l1.speed) == (110.0, 1, 12.5)
    assert l1.storage == pytest.approx(110 / 7.5)  # k_j L, real-valued
    assert l1.space_tt == pytest.approx(110 / 7.5)  # tau_j = 1 s per vehicle length
    movement = two_links.movements[("L1", "L2")]
    assert movement.internal_length == pytest.approx(15.0)
    assert movement.signal.windows == ((0.0, 22.0),)


@pytest.mark.parametrize("dt,crossing,arrival", [(0.0, 8.8, 18.8), (0.25, 9.0, 19.0)])
def test_lone_vehicle_free_flow_travel_time(two_links, dt, crossing, arrival):
    result = Engine(two_links, [Departure("v", 0.0, ("L1", "L2"))], TAU_F, REACTION, dt).run(100)
    # 110 m at 12.5 m/s to the stop line (green), 15 m intersection, 110 m: 235 / 12.5 s;
    # with a step, each event happens at the first step at or after it is due (8.8 -> 9.0),
    # while the vehicle's own clock runs on from the exact due time
    assert exits(result, "L1") == [pytest.approx(crossing)]
    assert result.visits["L1"][0].exit_due == pytest.approx(8.8)
    assert result.visits["L2"][0].arrive == pytest.approx(8.8 + 1.2)
    assert result.arrived == [pytest.approx(arrival)]


@pytest.mark.parametrize("dt", [0.0, 0.25])
def test_saturation_discharge_of_a_standing_queue(red_then_green, dt):
    """First crossing at onset + reaction, then one per tau_f while the green lasts.

    By hand: 31 + 12 * 1.67 = 51.04 < 52 <= 31 + 13 * 1.67, so 13 vehicles, within 1 of
    (G - reaction) / tau_f + 1 = 13.57. With dt = 0.25 each crossing happens at the first
    step at or after its due time, and the due times keep the exact 1.67 s spacing.
    """
    deps = [Departure(f"v{k}", 2.0 * k, ("L1", "L2")) for k in range(14)]  # all queued before 30 s
    result = Engine(red_then_green, deps, TAU_F, REACTION, dt).run(200)
    visits = [v for v in result.visits["L1"] if 30 <= v.exit < 52]
    assert len(exits(result, "L1")) == 14
    assert len(visits) == 13
    assert abs(len(visits) - ((22 - REACTION) / TAU_F + 1)) <= 1
    due = [31.0 + k * TAU_F for k in range(13)]
    assert [v.exit_due for v in visits] == pytest.approx(due)
    stepped = [math.ceil(d / dt - 1e-9) * dt for d in due] if dt else due
    assert [v.exit for v in visits] == pytest.approx(stepped)


def test_no_exit_during_red(two_links):
    deps = [Departure(f"v{k}", 1.0 * k, ("L1", "L2")) for k in range(120)]
    result = Engine(two_links, deps, TAU_F, REACTION, 0.25).run(600)
    crossings = exits(result, "L1")
    assert len(crossings) > 60
    assert all((t % 60) < 22 for t in crossings)
    assert max(t % 60 for t in crossings) > 20  # the green is used to its end


# L2 stores S = 110 / 7.5 = 14.67: the 15th vehicle needs N_down to reach x = 15 - S = 1/3
# one space trip (L / w = 14.67 s) earlier; the first exit's step is spread over the tau_f
# before it, so x is reached (1 - 1/3) * tau_f before that exit at 101 s. A vehicle crossing
# J1 needs the room only when it reaches L2, after the 15 m internal lane (1.2 s).
FIFTEENTH = 101.0 + 110 / 7.5 - (1 - (15 - 110 / 7.5)) * TAU_F - 15 / 12.5


@pytest.mark.parametrize("dt,expected", [(0.0, FIFTEENTH), (0.25, math.ceil(FIFTEENTH / 0.25) * 0.25)])
def test_full_link_admits_next_vehicle_space_tt_after_the_exit(spillback, dt, expected):
    deps = [Departure(f"v{k}", 1.67 * k, ("L1", "L2", "L3")) for k in range(30)]
    result = Engine(spillback, deps, TAU_F, REACTION, dt).run(400)
    l2_exits = exits(result, "L2")
    assert l2_exits[0] == pytest.approx(101.0)  # J2 green at 100, reaction 1 s
    l2 = result.visits["L2"]
    assert l2[14].entry_due == pytest.approx(FIFTEENTH)
    assert l2[14].entry == pytest.approx(expected)  # the 15th vehicle needs the first space


def test_upstream_head_waits_at_green_while_downstream_is_full(spillback):
    deps = [Departure(f"v{k}", 1.67 * k, ("L1", "L2", "L3")) for k in range(30)]
    result = Engine(spillback, deps, TAU_F, REACTION, 0.0).run(400)
    l2 = result.visits["L2"]
    filled = l2[13].entry  # L2 holds 14 vehicles from here on
    assert filled < 60
    head_ready = result.visits["L1"][14].ready  # J1 is always green: only L2 holds it
    assert head_ready < filled + 10
    assert not [t for t in exits(result, "L1") if filled < t < FIFTEENTH - 1e-9]


def test_stop_offset_storage_only_behind_a_stop_line(tmp_path):
    """Micro stores floor((L - offset) / l_eff) + 1 where the queue head stands at a stop
    line: 15 on the corridor's 110 m signalized links; elsewhere it is k_j L = L / l_eff."""
    net_file = corridor_net(tmp_path / "c", 3, 60, ALWAYS, [("Gr", 22), ("yr", 3), ("rr", 35)])
    paper = lift_network(net_file)
    measured = read_network(net_file, 7.5, 1.0, 0.0, stop_offset=0.9)
    assert [paper.links[x].storage for x in ("L1", "L2", "L3")] == pytest.approx([110 / 7.5] * 3)
    assert [measured.links[x].storage for x in ("L1", "L2", "L3")] == pytest.approx(
        [15, 15, 110 / 7.5])  # L3 ends the route
    assert measured.links["M"].storage == 27  # ends at J1's signal: ceil((200 - 0.9) / 7.5)
    chain = read_network(chain_net(tmp_path / "ch", [("A", 30.0, 2), ("B", 30.0, 1)]), 7.5, 1.0, 0.0, 0.9)
    assert chain.links["A"].storage == pytest.approx(8)  # unsignalized: 2 * 30 / 7.5
    assert storage(30.0, 2, 7.5, 0.0) == 8  # five fronts would need the fifth at the upstream end


def test_route_ending_vehicle_leaves_freely(tmp_path):
    net = lift_network(chain_net(tmp_path, [("A", 100.0, 1), ("B", 100.0, 1)]))
    deps = [Departure(f"v{k}", 0.0, ("A",)) for k in range(3)]
    result = Engine(net, deps, TAU_F, REACTION, 0.0).run(100)
    # admitted tau_f apart, each leaves A at its ready time
    assert result.arrived == [pytest.approx(8.0), pytest.approx(9.67), pytest.approx(11.34)]


def test_two_lanes_halve_the_headway(tmp_path):
    net = lift_network(chain_net(tmp_path, [("A", 100.0, 2), ("B", 100.0, 2)]))
    deps = [Departure(f"v{k}", 0.0, ("A", "B")) for k in range(4)]
    result = Engine(net, deps, TAU_F, REACTION, 0.0).run(100)
    entries = [v.entry for v in result.visits["A"]]
    assert entries == pytest.approx([0.0, 0.835, 1.67, 2.505])
    assert net.links["A"].storage == pytest.approx(2 * 100 / 7.5)


def test_yellow_as_green_option(tmp_path):
    net_file = corridor_net(tmp_path, 2, 60, ALWAYS, [("Gr", 22), ("yr", 3), ("rr", 35)])
    deps = [Departure(f"v{k}", 1.0 * k, ("L1", "L2")) for k in range(60)]
    plain = Engine(lift_network(net_file), deps, TAU_F, REACTION, 0.0).run(300)
    yellow = Engine(lift_network(net_file, yellow_is_green=True), deps, TAU_F, REACTION, 0.0).run(300)
    assert max(t % 60 for t in exits(plain, "L1")) < 22
    assert 22 <= max(t % 60 for t in exits(yellow, "L1")) < 25


def test_startup_headways_after_a_green_onset(red_then_green):
    """startup_headways (3.03, 2.0): after the first crossing at onset + reaction (31 s) the
    2nd queued vehicle crosses 3.03 s later, the 3rd 2.0 s after it, then one per tau_f:
    31, 34.03, 36.03, 37.70, ... while < 52 s, 12 vehicles (13 without); the next green
    starts over."""
    deps = [Departure(f"v{k}", 2.0 * k, ("L1", "L2")) for k in range(40)]
    result = Engine(red_then_green, deps, TAU_F, REACTION, 0.0, startup_headways=(3.03, 2.0)).run(200)
    visits = result.visits["L1"]
    first = [v.exit_due for v in visits if v.exit is not None and 30 <= v.exit < 52]
    assert first == pytest.approx([31.0, 34.03, 36.03] + [36.03 + k * TAU_F for k in range(1, 10)])
    second = [v.exit_due for v in visits if v.exit is not None and 90 <= v.exit < 112]
    assert second[:4] == pytest.approx([91.0, 94.03, 96.03, 97.70])
    plain = Engine(red_then_green, deps, TAU_F, REACTION, 0.0).run(200)
    assert len([v for v in plain.visits["L1"] if v.exit is not None and 30 <= v.exit < 52]) == 13


def test_turning_headway_at_one_signal(tmp_path):
    """tau_turn 2.5 s on A -> T (a left turn), tau_f on A -> S, one queue at J (green 0-50 s,
    red 50-60 s): queued at the red, alternating straight and turning, they cross at
    61 (reaction), then each after its own movement's headway: +2.5 (turn), +1.67, +2.5."""
    net = lift_network(tee_net(tmp_path, [(50, "GG"), (10, "rr")]))
    assert (net.movements[("A", "S")].turn, net.movements[("A", "T")].turn) == (False, True)
    routes = [("A", "S"), ("A", "T")]
    deps = [Departure(f"v{k}", 45.0 + 0.5 * k, routes[k % 2]) for k in range(4)]  # all reach J in the red
    result = Engine(net, deps, TAU_F, REACTION, 0.0, tau_turn=2.5).run(120)
    assert exits(result, "A") == pytest.approx([61.0, 63.5, 65.17, 67.67])
    straight = Engine(net, deps, TAU_F, REACTION, 0.0).run(120)
    assert exits(straight, "A") == pytest.approx([61.0, 62.67, 64.34, 66.01])


def test_signals_at_route_ends_switch(tmp_path):
    """A route ending on A leaves freely (SUMO's vehicles arrive before the stop line); with
    the scenario switch on it waits for the green of A's straight movement, as the reference
    LIFT code does."""
    net = lift_network(tee_net(tmp_path, [(30, "rr"), (30, "GG")]))
    deps = [Departure("v", 0.0, ("A",))]
    free = Engine(net, deps, TAU_F, REACTION, 0.0).run(120)
    held = Engine(net, deps, TAU_F, REACTION, 0.0, signals_at_route_ends=True).run(120)
    ready = net.links["A"].length / 12.5
    assert free.arrived == [pytest.approx(ready)]
    assert held.arrived == [pytest.approx(30.0 + REACTION)]


def test_a_green_too_short_for_the_reaction_fits_it(tmp_path):
    """J1 green 0-1 s, red to 60: no green outlasts the 1 s reaction plus a step, so a
    stopped head would never start. The movement's reaction becomes half of what its green
    leaves after one step, (1 - 0.25) / 2: a queued head crosses at onset + 0.375, within
    the green, one per cycle."""
    net = corridor_net(tmp_path, 2, 60, ALWAYS, [("Gr", 1), ("rr", 59)])
    network = lift_network(net)
    signal = network.movements[("L1", "L2")].signal
    assert signal.fitted(REACTION, 0.25).startup == pytest.approx(0.375) and signal.startup == math.inf
    deps = [Departure(f"v{k}", 2.0 * k, ("L1", "L2")) for k in range(3)]
    result = Engine(network, deps, TAU_F, REACTION, 0.25).run(400)
    assert exits(result, "L1") == pytest.approx([60.5, 120.5, 180.5])  # 60.375 rounds up to the step
