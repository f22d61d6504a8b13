"""The junction rules of LIFT and lwr against numbers computed by hand: the authors' start-up
rule on turns, each movement's own headway, the time speed changes cost, and yielding
(priority read from SUMO's right of way, the lag rule, Harders' capacity)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import sumolib

from lift_bench.calibration.junctions import JunctionMovement, Vehicle, build
from lift_bench.calibration.gap_fits import fit_gaps, fit_lag_rule, harders, lag_rule_counts
from lift_bench.models.lift import Departure, Engine, read_network
from lift_bench.models.lift.kinematics import rear_clear_time, speed_change_delay
from lift_bench.models.lift.signals import Signal
from lift_bench.models.lift.priority import harders as harders_veh_s
from lift_bench.models.lwr import LwrEngine
from lift_bench.presets import Gap

from .lift_nets import L_EFF, lift_network, tee_net, turn_lane_net

TAU_F, TAU_J, REACTION = 1.67, 1.0, 1.0
GAPS = {"straight": (6.8, 2.5, 1.5, "lag", 0.0, ()), "left": (7.7, 2.9, 0.9, "lag", 0.0, ()), "right": (9.3, 2.5, 1.1, "lag", 0.0, ()),
        "permissive": (6.3, 2.5, 0.9, "lag", 0.0, ())}
CAR = Vehicle(5.0, 2.5)


def exits(result, link):
    return sorted(v.exit for v in result.visits[link] if v.exit is not None)


def test_turn_startup_is_at_least_the_turn_headway(tmp_path):
    """startup_headways (3.03, 2.0), tau_turn 2.5, four turning vehicles queued at the red
    (green from 60 s): the authors' rule gives the 2nd max(3.03, 2.5) = 3.03 s, the 3rd
    max(2.0, 2.5) = 2.5 s, then tau_turn: 61, 64.03, 66.53, 69.03; without it the 3rd gets
    the start-up headway 2.0 s (66.03, 68.53); straight vehicles keep 2.0 s, then tau_f."""
    net = lift_network(tee_net(tmp_path, [(50, "GG"), (10, "rr")]))
    turning = [Departure(f"v{k}", 45.0 + 0.5 * k, ("A", "T")) for k in range(4)]
    straight = [Departure(f"v{k}", 45.0 + 0.5 * k, ("A", "S")) for k in range(4)]
    rules = {"tau_turn": 2.5, "startup_headways": (3.03, 2.0)}
    assert exits(Engine(net, turning, TAU_F, REACTION, 0.0, turn_startup=True, **rules).run(120), "A") == \
        pytest.approx([61.0, 64.03, 66.53, 69.03])
    assert exits(Engine(net, turning, TAU_F, REACTION, 0.0, **rules).run(120), "A") == \
        pytest.approx([61.0, 64.03, 66.03, 68.53])
    assert exits(Engine(net, straight, TAU_F, REACTION, 0.0, turn_startup=True, **rules).run(120), "A") == \
        pytest.approx([61.0, 64.03, 66.03, 66.03 + TAU_F])


def test_a_movement_discharges_at_its_own_fd_headway(tmp_path):
    """With movement_speeds, a queue discharging through the left turn A -> T leaves one per
    l_eff / v + tau_j, v its internal lane's speed as the net says it (slower than 12.5 m/s, so
    above tau_f); the straight movement keeps tau_f (its speed 12.5 m/s gives 1.6 s < 1.67 s)."""
    net_file = tee_net(tmp_path, [(50, "GG"), (10, "rr")])
    net = lift_network(net_file)
    sumo = sumolib.net.readNet(str(net_file), withInternal=True)
    (conn,) = sumo.getEdge("A").getOutgoing()[sumo.getEdge("T")]
    v = sumo.getLane(conn.getViaLaneID()).getSpeed()
    assert net.movements[("A", "T")].speed == pytest.approx(v) and v < 12.5
    headway = L_EFF / v + TAU_J
    assert headway > TAU_F
    turning = [Departure(f"v{k}", 45.0 + 0.5 * k, ("A", "T")) for k in range(5)]
    times = exits(Engine(net, turning, TAU_F, REACTION, 0.0, movement_speeds=True).run(200), "A")
    assert np.diff(times) == pytest.approx([headway] * 4)
    straight = [Departure(f"v{k}", 45.0 + 0.5 * k, ("A", "S")) for k in range(5)]
    times = exits(Engine(net, straight, TAU_F, REACTION, 0.0, movement_speeds=True).run(200), "A")
    assert np.diff(times) == pytest.approx([TAU_F] * 4)


def test_rear_clear_time_by_hand():
    """5 m at 13.89 m/s. From a standstill at 2.6 m/s^2: 1 m back it crosses at sqrt(5.2)
    m/s and covers the 5 m accelerating, (sqrt(5.2 + 26) - sqrt(5.2)) / 2.6; 30 m back at
    12.49 m/s, still below 13.89 after the 5 m; 35 m back at 13.49, at 13.89 after 2.11 m and
    the rest at that speed; 40 m back at speed already."""
    assert rear_clear_time(5.0, 13.89, 2.6) == pytest.approx(5.0 / 13.89)
    assert rear_clear_time(5.0, 13.89, None, 1.0) == pytest.approx(5.0 / 13.89)
    assert rear_clear_time(5.0, 13.89, 2.6, 1.0) == pytest.approx((31.2 ** 0.5 - 5.2 ** 0.5) / 2.6)
    assert rear_clear_time(5.0, 13.89, 2.6, 30.0) == pytest.approx((156.0 + 26.0) ** 0.5 / 2.6 - 156.0 ** 0.5 / 2.6)
    # from 35 m back: 13.49 m/s at the line, 13.89 after 2.11 m, the last 2.89 m at 13.89
    u = (2 * 2.6 * 35.0) ** 0.5
    x = (13.89 ** 2 - u * u) / 5.2
    assert rear_clear_time(5.0, 13.89, 2.6, 35.0) == pytest.approx((13.89 - u) / 2.6 + (5.0 - x) / 13.89)
    assert rear_clear_time(5.0, 13.89, 2.6, 40.0) == pytest.approx(5.0 / 13.89)


def test_speed_change_delay_by_hand():
    """13.89 m/s -> a 6.5 m/s turn -> 13.89 m/s, decel 4.5, accel 2.6 m/s^2: braking costs
    (13.89 - 6.5)^2 / (2 x 4.5 x 13.89) = 0.437 s, accelerating 7.39^2 / (2 x 2.6 x 13.89)
    = 0.756 s; a turn no slower than the links costs nothing."""
    assert speed_change_delay(13.89, 6.5, 13.89, 2.6, 4.5) == pytest.approx(0.4369 + 0.7561, abs=1e-3)
    assert speed_change_delay(13.89, 20.0, 13.89, 2.6, 4.5) == 0.0
    assert speed_change_delay(13.89, 13.89, 8.0, 2.6, 4.5) == pytest.approx(5.89 ** 2 / (2 * 4.5 * 13.89))


def test_speed_changes_are_lost_where_the_vehicle_brakes_and_accelerates():
    """13.89 -> 6.5 -> 13.89 m/s, decel 4.5, accel 2.6: braking takes (13.89^2 - 6.5^2) / 9 =
    16.7 m; on a 5 m link's last 5 m it costs (sqrt(6.5^2 + 2 x 4.5 x 5) - 6.5) / 4.5 - 5 / 13.89
    = 0.2713 s, the other 0.1656 s of its 0.4369 s on the link before (or on the 5 m link, at a
    route's start); accelerating takes 29.0 m, so a 200 m target link takes all 0.7561 s of
    it, a 10 m one (sqrt(6.5^2 + 2 x 2.6 x 10) - 6.5) / 2.6 - 10 / 13.89 = 0.5140 s and the
    link after it the rest. Behind a 0.25 m link, braking goes on over the links before as
    far as it takes: they add up to the whole, each its own metres' share."""
    from lift_bench.models.lift.kinematics import speed_change_spread

    assert speed_change_spread([5.0, 200.0], 13.89, 6.5, 4.5) == pytest.approx([0.2713, 0.1656], abs=1e-3)
    assert speed_change_spread([5.0], 13.89, 6.5, 4.5) == pytest.approx([0.4369], abs=1e-3)
    assert speed_change_spread([200.0], 13.89, 6.5, 2.6) == pytest.approx([0.7561], abs=1e-3)
    assert speed_change_spread([10.0, 300.0, 50.0], 13.89, 6.5, 2.6) == pytest.approx([0.5140, 0.7561 - 0.5140, 0.0],
                                                                                       abs=1e-3)
    tiny = speed_change_spread([0.25, 3.0, 100.0], 22.22, 6.5, 4.5)
    whole = (22.22 - 6.5) ** 2 / (2 * 4.5 * 22.22)
    assert sum(tiny) == pytest.approx(whole) and tiny[0] < 0.03 and tiny[1] < 0.3 and tiny[2] > 0.75 * whole
    assert speed_change_spread([5.0], 13.89, 13.89, 4.5) == [0.0]
    assert sum(speed_change_spread([5.0], 13.89, 6.5, 4.5) + speed_change_spread([200.0], 13.89, 6.5, 2.6)) == \
        pytest.approx(speed_change_delay(13.89, 6.5, 13.89, 2.6, 4.5))


def test_a_start_from_a_queue_loses_its_time_in_the_junction_then_on_the_link_after():
    """The first of a queue at 13.89 m/s, 2.6 m/s^2, from the line: 13.89^2 / (2 x 2.6 x
    13.89) = 2.671 s in all; over a 12 m internal lane sqrt(2 x 12 / 2.6) - 12 / 13.89 =
    2.174 s of it, the other 0.497 s on the link after; the second starts at sqrt(2 x 2.6 x
    7.5) = 6.24 m/s; the sixth is at speed; a movement without a speed loses nothing."""
    from lift_bench.models.lift.kinematics import queue_start_spread

    first = queue_start_spread(13.89, 2.6, 0, 7.5, (12.0, 200.0))
    assert first == pytest.approx([(24 / 2.6) ** 0.5 - 12 / 13.89, 13.89 / 5.2 - (24 / 2.6) ** 0.5 + 12 / 13.89])
    assert sum(first) == pytest.approx(13.89 / 5.2)
    v = (2 * 2.6 * 7.5) ** 0.5
    assert sum(queue_start_spread(13.89, 2.6, 1, 7.5, (12.0, 200.0))) == pytest.approx((13.89 - v) ** 2 / (5.2 * 13.89))
    assert queue_start_spread(13.89, 2.6, 5, 7.5, (12.0, 200.0)) == [0.0, 0.0]
    assert queue_start_spread(math.inf, 2.6, 0, 7.5, (12.0, 200.0)) == [0.0, 0.0]


def test_a_route_spreads_each_speed_change_over_the_links_where_it_happens():
    """A route 300 m, 0.25 m, 300 m with a right turn (22.22 -> 6.5 -> 13.89 m/s) off the
    0.25 m link and a straight movement onto it: the short link keeps what its quarter
    metre costs, the 300 m link before it the rest of the braking, the one after it the
    accelerating; a yielding movement's approach stays on its own link."""
    from lift_bench.models.lift.kinematics import route_delays, speed_change_spread
    from lift_bench.models.lift.state import Turn

    straight = Turn(0.0, None, False)
    right = Turn(0.0, None, True, delay=1.1, braking=(22.22, 6.5, 4.5), accelerating=(13.89, 6.5, 2.6))
    delays = route_delays([straight, right], [300.0, 0.25, 300.0])
    braking = speed_change_spread([0.25, 300.0], 22.22, 6.5, 4.5)
    assert delays == pytest.approx((braking[1], braking[0] + 1.1, sum(speed_change_spread([300.0], 13.89, 6.5, 2.6))))
    assert braking[0] < 0.03 and delays[0] > 1.2


def test_a_lone_vehicle_loses_its_speed_changes(tmp_path):
    """With the vehicles' kinematics, a lone vehicle through the turn A -> T reaches A's stop
    line later by the movement's speed-change delay; one departing from standing, also by
    v / (2 a) (accelerating to v at a costs half the time it takes)."""
    net_file = tee_net(tmp_path, [(60, "GG")])
    plain = lift_network(net_file)
    kinematic = read_network(net_file, L_EFF, TAU_J, 0.0, kinematics=(2.6, 4.5))
    movement = kinematic.movements[("A", "T")]
    expected = speed_change_delay(12.5, movement.speed, 12.5, 2.6, 4.5)
    assert movement.delay == pytest.approx(expected) and expected > 0.3
    moving = [Departure("v", 0.0, ("A", "T"))]
    standing = [Departure("v", 0.0, ("A", "T"), standing=True)]
    free = Engine(plain, moving, TAU_F, REACTION, 0.0).run(120).arrived[0]
    assert Engine(kinematic, moving, TAU_F, REACTION, 0.0, accel=2.6).run(120).arrived[0] == \
        pytest.approx(free + expected)
    assert Engine(kinematic, standing, TAU_F, REACTION, 0.0, accel=2.6).run(120).arrived[0] == \
        pytest.approx(free + expected + 12.5 / (2 * 2.6))


@pytest.fixture(scope="module")
def merge(tmp_path_factory):
    """A minor road S joining the major road W-E of a priority junction, turning right into
    it (into Eout, where W's vehicles go): SUMO's test junction of ``calibrate``."""
    m = JunctionMovement("right", "minor", 13.89, 1, 9.03, 6.51)
    return build(tmp_path_factory.mktemp("merge"), m, CAR, [], None, 100.0).net


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    """The same junction, the minor road S crossing the major road straight on to N."""
    m = JunctionMovement("straight", "minor", 13.89, 1, 14.4, 13.89)
    return build(tmp_path_factory.mktemp("crossing"), m, CAR, [], None, 100.0).net


def test_priority_is_read_from_sumo(merge):
    """S -> Eout is a minor link: it yields (no stop, at all times) to W's straight
    vehicles into Eout; the major movements do not yield."""
    net = read_network(merge, L_EFF, TAU_J, 0.0)
    right = net.movements[("S", "Eout")].right
    assert right is not None and right.direction == "right" and not right.stop and right.at(0.0)
    assert ("W", "Eout") in right.foes
    assert all(a in ("W", "E") for a, _ in right.foes)
    assert net.movements[("W", "Eout")].right is None and net.movements[("E", "Wout")].right is None


def test_lag_rule_by_hand(crossing):
    """Major vehicles cross C at 20, 40, 60, ... s; minor vehicles queue on S from the start
    to cross straight on. A minor vehicle crosses only a critical gap (6.8 s) after the last
    major crossing and a follow-up (2.5 s) after the minor before it: in the gap from 40 s at
    46.8, 49.3, 51.8, 54.3, 56.8 and 59.3 s (the lag to the last major vehicle decides, as in
    Harders' model); the majors are not held."""
    net = read_network(crossing, L_EFF, TAU_J, 0.0)
    right = net.movements[("S", "Nout")].right
    assert {("W", "Eout"), ("E", "Wout")} <= set(right.foes) and right.direction == "straight"
    w = net.links["W"].length / net.links["W"].speed  # W's free trip to C
    majors = [Departure(f"M{k}", 20.0 * (k + 1) - w, ("W", "Eout")) for k in range(6)]
    minors = [Departure(f"m{k}", 0.0, ("S", "Nout")) for k in range(60)]
    result = Engine(net, majors + minors, TAU_F, REACTION, 0.0, gaps=GAPS).run(200.0)
    major_times = exits(result, "W")
    assert major_times == pytest.approx([20.0 * (k + 1) for k in range(6)])
    minor_times = exits(result, "S")
    assert [t for t in minor_times if 40.0 < t <= 60.0] == pytest.approx([46.8, 49.3, 51.8, 54.3, 56.8, 59.3])
    assert all(t - max(m for m in major_times if m <= t) >= 6.8 - 1e-9 for t in minor_times if t > 20.0)


def _poisson(rate: float, horizon: float, seed: int, start: float = 0.0) -> list[float]:
    rng = np.random.default_rng(seed)
    t, out = start, []
    while True:
        t += rng.exponential(1.0 / rate)
        if t >= horizon:
            return out
        out.append(t)


@pytest.mark.parametrize("flow", [300.0, 900.0, 1500.0])
def test_lag_rule_on_a_poisson_stream_is_harders(merge, flow):
    """A saturated minor stream against a Poisson major stream (exact times, no step): LIFT's
    lag rule passes Harders' q e^{-q t_c} / (1 - e^{-q t_f}) (its gaps are the stream's
    headways; 4 h, within 6 %)."""
    net = read_network(merge, L_EFF, TAU_J, 0.0)
    w = net.links["W"].length / net.links["W"].speed
    horizon = 4 * 3600.0
    arrivals = _poisson(flow / 3600.0, horizon, 7, start=w)
    majors = [Departure(f"M{k}", t - w, ("W", "Eout")) for k, t in enumerate(arrivals)]
    minors = [Departure(f"m{k}", 0.25 * k, ("S", "Eout")) for k in range(int(horizon / 0.25))]
    result = Engine(net, majors + minors, 0.5, REACTION, 0.0, gaps=GAPS).run(horizon)
    crossed = exits(result, "W")
    q = len(crossed) / (crossed[-1] - crossed[0])
    minor = [t for t in exits(result, "S") if 600.0 <= t < horizon]
    capacity = len(minor) / (horizon - 600.0)
    assert capacity == pytest.approx(harders_veh_s(q, *GAPS["right"][:2]), rel=0.06)


# the two gates by hand: the minors' capacity (veh/s) against the averaged major flow (veh/s)
GATE_CASES = {
    "harders": ((6.8, 2.5, 1.5, "harders", 0.0, ()), lambda q: harders_veh_s(q, 6.8, 2.5)),
    "curve": ((6.8, 2.5, 1.5, "curve", 0.0, ((0.0, 1.0 / 60.0), (0.4, 0.1))), lambda q: 0.4 - 0.3 * min(q * 60.0, 1.0)),
}


@pytest.mark.parametrize("rule", sorted(GATE_CASES))
def test_gate_by_hand(crossing, rule):
    """A gate (straight minor): minor vehicles queue on S from the start to cross straight
    on, and one major vehicle crosses at 30 s. Before it the minors go the capacity's
    headway at no major flow apart (Harders': the follow-up, 2.5 s; the ``curve`` here, 0.4
    veh/s at no flow falling linearly to 0.1 veh/s at 1/60 veh/s and held beyond: 2.5 s
    too); after it each goes when the time since the minor before it reaches the headway
    1 / c of the capacity against the major flow averaged then, e^{-(s - 30) / 60} / 60
    veh/s (solved here with brentq); the lag rule is not applied (a minor crosses within
    6.8 s of the major one)."""
    from scipy.optimize import brentq

    gap, capacity = GATE_CASES[rule]
    net = read_network(crossing, L_EFF, TAU_J, 0.0)
    w = net.links["W"].length / net.links["W"].speed
    minors = [Departure(f"m{k}", 0.0, ("S", "Nout")) for k in range(60)]
    result = Engine(net, [Departure("M", 30.0 - w, ("W", "Eout"))] + minors, TAU_F, REACTION, 0.0,
                    gaps=dict(GAPS, straight=gap), major_window=60.0).run(120.0)
    (major,) = exits(result, "W")
    assert major == pytest.approx(30.0, abs=0.5)
    times = exits(result, "S")
    before = [t for t in times if t <= major]
    assert np.diff(before) == pytest.approx([2.5] * (len(before) - 1))

    def headway(s):
        return 1.0 / capacity(math.exp(-(s - major) / 60.0) / 60.0)

    expected, previous = [], before[-1]
    while True:
        start = max(previous, major)
        s = start if previous + headway(start) <= start else brentq(lambda x: previous + headway(x) - x, start,
                                                                     previous + headway(start))
        if s > 120.0:
            break
        expected.append(s)
        previous = s
    after = [t for t in times if t > major]
    assert len(after) == len(expected) > 5
    assert after == pytest.approx(expected, abs=1e-4)
    assert after[0] - major < 6.8


def test_a_curve_is_corrected_by_lifts_own_run():
    """Each point of a curve gate's curve is scaled by micro's capacity over LIFT's at its
    flow, then kept from rising with the flow; a curve with another number of points than
    the flows, or a flow where LIFT passed nothing and micro some, is not corrected."""
    from lift_bench.calibration.model_runs import corrected_curve

    curve = ((0.0, 1400.0), (300.0, 800.0), (600.0, 300.0), (900.0, 100.0))
    micro, lift = [1400.0, 700.0, 330.0, 0.0], [1400.0, 800.0, 300.0, 50.0]
    assert corrected_curve(curve, micro, lift) == ((0.0, 1400.0), (300.0, 700.0), (600.0, 330.0), (900.0, 0.0))
    assert corrected_curve(curve, micro, [1400.0, 500.0, 100.0, 50.0]) == (
        (0.0, 1400.0), (300.0, 1120.0), (600.0, 990.0), (900.0, 0.0))
    assert corrected_curve(curve[:3], micro, lift) == ()
    assert corrected_curve(curve, [1400.0, 700.0, 330.0, 10.0], [1400.0, 800.0, 300.0, 0.0]) == ()


def test_a_curve_gate_needs_its_curve():
    assert "needs a curve" in Gap(critical_gap=6.8, follow_up=2.5, rule="curve").validate()
    assert Gap(critical_gap=6.8, follow_up=2.5, rule="curve", min_lag=2.0, curve=[[0, 1440], [600, 360]]).validate() is None
    assert "min_lag" in Gap(critical_gap=6.8, follow_up=2.5, rule="lag", min_lag=2.0).validate()


def test_the_gate_waits_its_least_lag(crossing):
    """The ``harders`` rule with a least lag of 4 s (straight minor 6.8 / 2.5 s): a major
    platoon 3 s apart from 30 s, closer than the lag, holds the minor vehicles until 4 s
    after its last one (the gate's headway since the minor before has long passed by then),
    and none crosses within 4 s of a major vehicle; without the lag the gate lets minor
    vehicles into the platoon."""
    net = read_network(crossing, L_EFF, TAU_J, 0.0)
    w = net.links["W"].length / net.links["W"].speed
    majors = [Departure(f"M{k}", 30.0 + 3.0 * k - w, ("W", "Eout")) for k in range(8)]
    minors = [Departure(f"m{k}", 0.0, ("S", "Nout")) for k in range(40)]
    crossed = {}
    for lag in (4.0, 0.0):
        gaps = dict(GAPS, straight=(6.8, 2.5, 1.5, "harders", lag, ()))
        result = Engine(net, majors + minors, TAU_F, REACTION, 0.0, gaps=gaps, major_window=60.0).run(120.0)
        crossed[lag] = exits(result, "W"), exits(result, "S")
    major, minor = crossed[4.0]
    assert major == pytest.approx([30.0 + 3.0 * k for k in range(8)], abs=0.5)
    assert not [t for t in minor if major[0] - 1e-9 <= t < major[-1] + 4.0 - 1e-9]
    assert min(t for t in minor if t > major[-1]) == pytest.approx(major[-1] + 4.0)
    assert all(t - max(m for m in major if m <= t) >= 4.0 - 1e-9 for t in minor if t > major[0])
    major, minor = crossed[0.0]
    assert [t for t in minor if major[0] < t < major[-1]]


def test_harders_gate_passes_harders_capacity(merge):
    """LIFT with the ``harders`` rule on the merge, majors every 5 s for an hour (0.2 veh/s):
    the minor stream passes Harders' capacity at 0.2 veh/s (within 3 %), as lwr does."""
    net = read_network(merge, L_EFF, TAU_J, 0.0)
    horizon = 3600.0
    majors = [Departure(f"M{k}", 5.0 * k, ("W", "Eout")) for k in range(int(horizon / 5.0))]
    minors = [Departure(f"m{k}", 0.5 * k, ("S", "Eout")) for k in range(int(horizon / 0.5))]
    gaps = dict(GAPS, right=(9.3, 2.5, 1.1, "harders", 0.0, ()))
    result = Engine(net, majors + minors, TAU_F, REACTION, 0.0, gaps=gaps).run(horizon)
    minor = [t for t in exits(result, "S") if t >= 600.0]
    assert len(minor) / (horizon - 600.0) == pytest.approx(harders_veh_s(0.2, 9.3, 2.5), rel=0.03)


def test_lwr_yields_harders_capacity(merge, tmp_path):
    """lwr on the same junction, majors every 5 s (q = 0.2 veh/s, smooth over the 30 s
    window): the minor stream passes Harders' capacity at 0.2 veh/s; without yielding its
    own FD's capacity."""
    net = read_network(merge, L_EFF, TAU_J, 0.0)
    w = net.links["W"].length / net.links["W"].speed
    horizon = 3600.0
    majors = [Departure(f"M{k}", 5.0 * k, ("W", "Eout")) for k in range(int(horizon / 5.0))]
    minors = [Departure(f"m{k}", 0.5 * k, ("S", "Eout")) for k in range(int(horizon / 0.5))]
    deps = majors + minors
    result = LwrEngine(net, deps, TAU_F, 0.5, horizon, gaps=GAPS).run()
    arrived = [t for d, t in zip(result.departures, result.arrived) if d.id.startswith("m") and t is not None
               and t >= 600.0]
    capacity = len(arrived) / (horizon - 600.0)
    assert capacity == pytest.approx(harders_veh_s(0.2, *GAPS["right"][:2]), rel=0.03)
    free = LwrEngine(net, deps, TAU_F, 0.5, horizon).run()
    unhindered = [t for d, t in zip(free.departures, free.arrived) if d.id.startswith("m") and t is not None
                  and 600.0 <= t < horizon - w]
    assert len(unhindered) / (horizon - w - 600.0) > 2 * capacity


def test_lwr_yields_its_capacity_curve(merge):
    """lwr with a capacity curve for right minor links (the preset's veh/h, per lane) on the
    same junction: majors every 5 s (720 veh/h) pass 400 + 120 / 300 * (100 - 400) = 280
    veh/h, linear between the points; every 2.5 s (1 440 veh/h, past the last point) the last
    point's 100 veh/h."""
    from lift_bench.models.lwr_model import _curves
    from lift_bench.presets import Gap, load_preset

    params = load_preset("paper").for_scenario("corridor", "corridor")
    curve = [[0.0, 1440.0], [600.0, 400.0], [900.0, 100.0]]
    gaps = dataclasses.replace(params.lift.gaps, right=Gap(critical_gap=9.3, follow_up=2.5, curve=curve))
    params = dataclasses.replace(params, lift=dataclasses.replace(params.lift, yielding=True, gaps=gaps))
    net = read_network(merge, L_EFF, TAU_J, 0.0)
    horizon = 3600.0
    minors = [Departure(f"m{k}", 0.5 * k, ("S", "Eout")) for k in range(int(horizon / 0.5))]
    for headway, expected in ((5.0, 280.0), (2.5, 100.0)):
        majors = [Departure(f"M{k}", headway * k, ("W", "Eout")) for k in range(int(horizon / headway))]
        result = LwrEngine(net, majors + minors, TAU_F, 0.5, horizon, gaps=GAPS, curves=_curves(params)).run()
        arrived = [t for d, t in zip(result.departures, result.arrived) if d.id.startswith("m") and t is not None
                   and t >= 600.0]
        assert len(arrived) / (horizon - 600.0) * 3600.0 == pytest.approx(expected, rel=0.03), headway


def test_the_capacity_curve_fit_recovers_the_curve_that_made_the_counts():
    """lwr's capacity curve replayed on Poisson major streams (the curve at the major flow
    averaged over 30 s, integrated) makes counts; fitted to them, it returns its points
    (at each flow's mean of the averaged flow). A curve that would rise with the major flow
    comes back never rising."""
    from lift_bench.calibration.gap_fits import _averaged_flow, fit_capacity_curve
    from lift_bench.calibration.movements import FLOWS

    rng = np.random.default_rng(7)
    start, end, step = 300.0, 2100.0, 0.5
    majors = [np.sort(rng.uniform(0.0, end, rng.poisson(q / 3600.0 * end))) for q in FLOWS]
    times = np.arange(step, end + step / 2, step)
    averaged = [_averaged_flow(m, times, 30.0, step)[times > start] * 3600.0 for m in majors]
    knots = np.round([f.mean() for f in averaged], 1)
    for truth in (harders(knots, 7.0, 2.6), np.array([1400.0, 700.0, 350.0, 400.0, 120.0, 60.0, 20.0])):
        counts = [np.interp(f, knots, truth).sum() * step / 3600.0 for f in averaged]
        curve = fit_capacity_curve(list(zip(majors, counts)), start, end, 30.0)
        assert [q for q, _ in curve] == pytest.approx(list(knots), abs=0.05)
        capacities = np.array([c for _, c in curve])
        assert np.all(np.diff(capacities) <= 0)
        if truth[3] < truth[2]:
            assert capacities == pytest.approx(truth, abs=0.1)
        else:  # the rise is flattened: the two points share one capacity between theirs
            assert capacities[2] == capacities[3] and truth[2] < capacities[2] < truth[3]


def test_harders_fit_recovers_its_parameters():
    """fit_gaps on points of a Harders curve returns its critical gap and follow-up."""
    flows = np.arange(0.0, 1801.0, 300.0)
    assert fit_gaps(flows, harders(flows, 7.1, 2.6)) == pytest.approx((7.1, 2.6), abs=0.01)
    assert harders([0.0], 7.1, 2.6)[0] == pytest.approx(3600 / 2.6)
    assert math.isclose(float(harders([900.0], 7.1, 2.6)[0]), 3600 * harders_veh_s(0.25, 7.1, 2.6))


def test_yellow_used_extends_only_the_green_before_it_and_at_most_the_yellow():
    """``yellow_used`` seconds of a yellow right after a green count as green; a yellow
    that follows a red does not; inf is ``yellow_is_green`` (the whole yellow)."""
    import math


    phases = [(20.0, "G"), (3.0, "y"), (30.0, "r"), (3.0, "y"), (4.0, "r")]
    assert Signal.from_phases(phases, 0, 0.0, 0.0).windows == ((0.0, 20.0),)
    assert Signal.from_phases(phases, 0, 0.0, 2.0).windows == ((0.0, 22.0),)
    assert Signal.from_phases(phases, 0, 0.0, 5.0).windows == ((0.0, 23.0),)
    assert Signal.from_phases(phases, 0, 0.0, math.inf).windows == ((0.0, 23.0), (53.0, 56.0))


def test_lag_rule_counts_by_hand():
    """Majors at 10 and 30 s, window [0, 40), critical gap 6 s, follow-up 2.5 s: before 10
    the queue goes at 0, 2.5, 5, 7.5 (4); after 10: 16, 18.5, 21, 23.5, 26, 28.5 (6); after
    30: 36, 38.5 (2): 12. A 21 s critical gap leaves only the first four."""

    assert list(lag_rule_counts([10.0, 30.0], 0.0, 40.0, [6.0, 21.0], 2.5)) == [12.0, 4.0]
    # and the fit recovers the rule's own parameters from counts it made
    rng = np.random.default_rng(3)
    runs = []
    for q in (0.0, 0.1, 0.2, 0.3):
        majors = np.cumsum(rng.exponential(1.0 / q, 400)) if q else []
        runs.append((majors, float(lag_rule_counts(majors, 100.0, 1900.0, [7.3], 2.6)[0])))
    t_c, t_f = fit_lag_rule(runs, 100.0, 1900.0)
    assert t_f == pytest.approx(2.6, abs=0.02) and t_c == pytest.approx(7.3, abs=0.1)


def test_gate_rule_counts_and_the_rule_chosen():
    """The ``harders`` rule replayed: with no major vehicle, one crossing a follow-up; on a
    steady stream (a major every 4 s, 0.25 veh/s), Harders' capacity at its flow once the
    average has settled. Its fit recovers its own parameters from counts it made, and of
    the two rules the calibration takes the one that made the counts."""
    from lift_bench.calibration.gap_fits import fit_gate_rule, gate_rule_counts
    from lift_bench.calibration.movements import FLOWS, MovementType, Row, _fit_gap_rules

    assert gate_rule_counts([], 0.0, 100.0, [7.0], 2.5, 60.0)[0] == pytest.approx(40.0)
    steady = np.arange(0.0, 4000.0, 4.0)
    assert gate_rule_counts(steady, 1000.0, 4000.0, [7.0], 2.5, 60.0)[0] == pytest.approx(
        3000.0 * harders_veh_s(0.25, 7.0, 2.5), rel=0.01)
    rng = np.random.default_rng(5)
    majors = {q: np.sort(rng.uniform(0.0, 2100.0, rng.poisson(q / 3600.0 * 2100.0))) for q in FLOWS}
    for rule, count in (("harders", lambda m: gate_rule_counts(m, 300.0, 2100.0, [8.2], 2.6, 60.0)[0]),
                        ("lag", lambda m: lag_rule_counts(m, 300.0, 2100.0, [8.2], 2.6)[0])):
        runs = [(majors[q], float(count(majors[q]))) for q in FLOWS]
        if rule == "harders":
            assert fit_gate_rule(runs, 300.0, 2100.0, 60.0) == pytest.approx((8.2, 2.6), abs=0.02)
        row = Row(MovementType("right", "minor", 1, 13.89, 1, 9.03, 6.51))
        _fit_gap_rules(row, [{"majors": m, "capacity": c / 1800.0 * 3600.0} for m, c in runs], FLOWS, 1, 300.0,
                       1800.0, 60.0, 30.0)
        assert row.lift_rule == rule
    # Harders' formula is fitted per lane, as lwr applies it: two lanes, each a 2.6 s follow-up
    two = Row(MovementType("right", "minor", 1, 13.89, 2, 9.03, 6.51))
    runs = [{"majors": majors[q], "capacity": 2 * float(harders([q], 8.2, 2.6)[0])} for q in FLOWS]
    _fit_gap_rules(two, runs, FLOWS, 1, 300.0, 1800.0, 60.0, 30.0)
    assert (two.critical_gap, two.follow_up) == pytest.approx((8.2, 2.6), abs=0.05)
    assert two.fitted([600.0])[0] == pytest.approx(2 * float(harders([600.0], 8.2, 2.6)[0]), rel=0.01)


def test_the_gate_with_a_least_lag_replayed_and_fitted():
    """The gate with a least lag replayed: without a lag it counts what the integral of
    Harders' capacity does, or up to 6 % more (the replay takes each headway at the flow
    when the vehicle crosses, as LIFT does, and the flow decays between major vehicles, where
    the integral averages the capacity over the headway); against a stream whose vehicles come
    at least 1.6 s apart, a lag the formula does not see costs crossings, most at the
    heaviest flow; and the fit recovers the critical gap and lag that made the counts."""
    from lift_bench.calibration.gap_fits import fit_gate_lag, gate_lag_counts, gate_rule_counts
    from lift_bench.calibration.movements import FLOWS

    rng = np.random.default_rng(11)
    streams = {q: np.cumsum(1.6 + rng.exponential(max(3600.0 / q - 1.6, 0.01), int(q * 0.6))) if q else np.array([])
               for q in FLOWS}
    for q, m in streams.items():
        without = gate_lag_counts(m, 300.0, 2100.0, [8.0], [0.0], 2.6, 60.0)[0, 0]
        integral = gate_rule_counts(m, 300.0, 2100.0, [8.0], 2.6, 60.0)[0]
        assert integral - 1.0 <= without <= 1.06 * integral + 1.0
    counts = {q: gate_lag_counts(m, 300.0, 2100.0, [8.0], [0.0, 3.0], 2.6, 60.0)[0] for q, m in streams.items()}
    assert counts[1800.0][1] < 0.5 * counts[1800.0][0] and counts[300.0][1] > 0.9 * counts[300.0][0]
    runs = [(m, float(counts[q][1])) for q, m in streams.items()]
    assert fit_gate_lag(runs, 300.0, 2100.0, 60.0, 8.5, 2.6) == pytest.approx((8.0, 3.0), abs=0.06)


@pytest.mark.parametrize("direction, control", [("straight", "minor"), ("left", "minor"), ("right", "minor"),
                                                ("uturn", "minor"), ("left", "permissive"), ("uturn", "permissive")])
def test_the_gap_tests_major_streams_are_the_movements_foes(tmp_path, direction, control):
    """On each gap-acceptance test junction, the streams fed as the major flow are ones SUMO
    makes the measured movement yield to (read by LIFT from the net's right of way): a
    turnaround from the minor road yields to the major road's turns into its exit, not to
    the major road straight through, so that is what its test feeds."""
    from lift_bench.calibration.junctions import TARGETS, link_states, major_routes
    from lift_bench.models.lift.priority import gap_kind

    m = JunctionMovement(direction, control, 13.89, 1, 9.0, 6.5)
    target = f"{TARGETS[direction]}out"
    signal = None
    if control == "permissive":
        probe = build(tmp_path / "probe", m, CAR, [], None, 1.0, traffic_light=True)
        signal = ((100.0, link_states(probe.net, {("N", "Sout")}, {("S", target)})),)
    net = read_network(build(tmp_path, m, CAR, [], signal, 100.0).net, L_EFF, TAU_J, 0.0)
    right = net.movements[("S", target)].right
    assert right is not None and right.kind == gap_kind(direction, control == "permissive")
    for route in major_routes(m).values():
        assert tuple(route.split()) in right.foes, (route, right.foes)


def test_a_heavy_major_stream_holds_the_gate_until_its_flow_has_decayed(crossing):
    """Behind a major platoon of 300 vehicles at capacity (its averaged flow near 0.6 veh/s,
    where Harders' headway against it is some 80 s for a straight minor, and far longer when
    it is heavier) the minor vehicles crossing it still go, each once the headway of the
    averaged flow then has passed since the one before: found, not lost to a bracket that
    was too short or a bisection that never ends."""
    net = read_network(crossing, L_EFF, TAU_J, 0.0)
    gaps = dict(GAPS, straight=(6.8, 2.5, 1.5, "harders", 0.0, ()))
    majors = [Departure(f"M{k}", TAU_F * k, ("W", "Eout")) for k in range(300)]
    minors = [Departure(f"m{k}", 0.0, ("S", "Nout")) for k in range(20)]
    result = Engine(net, majors + minors, TAU_F, REACTION, 0.0, gaps=gaps, major_window=60.0).run(3600.0)
    major, minor = exits(result, "W"), exits(result, "S")
    assert len(major) == 300 and len(minor) == 20

    def flow(s):  # the engine's average, replayed from the major crossings before s
        rate, at = 0.0, 0.0
        for t in (t for t in major if t <= s):
            rate, at = rate * math.exp(-(t - at) / 60.0) + 1.0 / 60.0, t
        return rate * math.exp(-(s - at) / 60.0)

    headways = [(b - a, 1.0 / harders_veh_s(flow(b), 6.8, 2.5)) for a, b in zip(minor, minor[1:]) if b > major[0]]
    assert [h for h, _ in headways] == pytest.approx([h for _, h in headways], abs=1e-4)
    assert max(h for h, _ in headways) > 60.0  # one waited longer than the window itself


def test_a_permissive_turner_lets_the_opposite_queue_that_stood_at_the_red_go_first(tmp_path):
    """A red of 60 s, then a green: N's left turner (a permissive 'g') and S's straight queue
    (a 'G', its foe) both stood at the red. The lag rule alone, which sees only crossings
    that have happened, lets the turner go at the onset, as early as S's first vehicle; it
    waits for that one, then for the critical gap after S's last crossing of the discharge:
    with S's 4 vehicles crossing at 61, 62.67, 64.34, 66.01 s (the reaction, then tau_f),
    the turner crosses at 66.01 + 6.3 s. Without S's queue it goes at 61 s."""
    from lift_bench.calibration.junctions import link_states

    m = JunctionMovement("straight", "signalized", 13.89, 1, 14.4, 13.89)
    probe = build(tmp_path / "probe", m, CAR, [], None, 1.0, traffic_light=True)
    green = link_states(probe.net, {("S", "Nout")}, {("N", "Eout")})
    net = read_network(build(tmp_path, m, CAR, [], ((60.0, "r" * len(green)), (120.0, green)), 180.0).net,
                       L_EFF, TAU_J, 0.0)
    assert ("S", "Nout") in net.movements[("N", "Eout")].right.foes
    turner = [Departure("t", 0.0, ("N", "Eout"))]
    queue = [Departure(f"s{k}", 2.0 * k, ("S", "Nout")) for k in range(4)]
    alone = Engine(net, turner, TAU_F, REACTION, 0.0, gaps=GAPS).run(180.0)
    assert exits(alone, "N") == pytest.approx([61.0])
    both = Engine(net, turner + queue, TAU_F, REACTION, 0.0, gaps=GAPS).run(180.0)
    assert exits(both, "S") == pytest.approx([61.0 + TAU_F * k for k in range(4)])
    assert exits(both, "N") == pytest.approx([61.0 + 3 * TAU_F + 6.3])


def test_a_vehicle_behind_a_slow_turner_in_its_one_lane_crosses_at_the_turners_headway(tmp_path):
    """With movement_speeds, a straight vehicle right behind a left turner on A's one lane
    crosses the turner's own headway after it (l_eff / v_turn + tau_j, above tau_f: it cannot
    pass it and follows it at its speed), a turner behind a straight vehicle its own
    headway, and a straight one behind a straight one tau_f: 61, +h, +h, +tau_f; in a
    start-up each the longer of its start-up headway and those."""
    net_file = tee_net(tmp_path, [(50, "GG"), (10, "rr")])
    net = lift_network(net_file)
    headway = L_EFF / net.movements[("A", "T")].speed + TAU_J
    assert headway > TAU_F + 0.2
    order = [("A", "T"), ("A", "S"), ("A", "T"), ("A", "S"), ("A", "S")]
    queue = [Departure(f"v{k}", 45.0 + 0.5 * k, route) for k, route in enumerate(order)]
    times = exits(Engine(net, queue, TAU_F, REACTION, 0.0, movement_speeds=True).run(200), "A")
    assert np.diff(times) == pytest.approx([headway, headway, headway, TAU_F])
    # in a start-up too: the start-up headway, or the turner's where that is longer
    startup = (2.72, 2.0, 1.77)
    times = exits(Engine(net, queue, TAU_F, REACTION, 0.0, movement_speeds=True, startup_headways=startup).run(200),
                  "A")
    assert np.diff(times) == pytest.approx([2.72, max(2.0, headway), max(1.77, headway), TAU_F])


def test_a_turners_slowness_fades_over_the_vehicles_behind_it_with_recovery(tmp_path):
    """recovery 0.6, the queue T S S S S on A's one lane from a red: the turner at 61 s, the
    straight vehicle behind it the turner's headway h, the next ones tau_f + 0.6^k (h - tau_f)
    (k = 1, 2, 3: each keeps that share of its leader's excess). A straight vehicle that
    reached the line after the queue had gone was not held to its headway and hands nothing
    on: the one right behind it keeps tau_f."""
    net = lift_network(tee_net(tmp_path, [(50, "GG"), (10, "rr")]))
    h = L_EFF / net.movements[("A", "T")].speed + TAU_J
    excess = h - TAU_F
    order = [("A", "T"), ("A", "S"), ("A", "S"), ("A", "S"), ("A", "S")]
    queue = [Departure(f"v{k}", 45.0 + 0.5 * k, route) for k, route in enumerate(order)]
    late = [Departure("late", 90.0, ("A", "S")), Departure("next", 90.5, ("A", "S"))]
    times = exits(Engine(net, queue + late, TAU_F, REACTION, 0.0, movement_speeds=True, recovery=0.6).run(200), "A")
    assert np.diff(times[:5]) == pytest.approx([h, TAU_F + 0.6 * excess, TAU_F + 0.36 * excess,
                                                TAU_F + 0.216 * excess])
    assert times[6] - times[5] == pytest.approx(TAU_F)
    # without it, only the vehicle right behind the turner is slowed
    times = exits(Engine(net, queue, TAU_F, REACTION, 0.0, movement_speeds=True).run(200), "A")
    assert np.diff(times) == pytest.approx([h, TAU_F, TAU_F, TAU_F])


def test_the_yellow_a_vehicle_cannot_stop_in_by_hand(tmp_path):
    """v / 2b straight on (13.89 m/s at 4.5 m/s^2: 1.543 s); braking to an 8 m/s turn over
    the last (v^2 - u^2) / 2b metres, u^2 / 2bv + (v - u) / b = 0.512 + 1.309 s. With
    ``yellow_decel`` each signalized movement's green runs on for its own time, at most the
    yellow: A -> T (the tee's left turn) longer than A -> S."""
    from lift_bench.models.lift.kinematics import unstoppable_time

    assert unstoppable_time(13.89, 13.89, 4.5) == pytest.approx(13.89 / 9.0)
    assert unstoppable_time(13.89, 8.0, 4.5) == pytest.approx(64.0 / (9.0 * 13.89) + 5.89 / 4.5)
    assert unstoppable_time(13.89, 20.0, 4.5) == pytest.approx(13.89 / 9.0)
    net_file = tee_net(tmp_path, [(20, "GG"), (3, "yy"), (30, "rr")])
    kinematic = read_network(net_file, L_EFF, TAU_J, 0.0, yellow_decel=4.5)
    plain = read_network(net_file, L_EFF, TAU_J, 0.0)
    for to in ("S", "T"):
        movement = kinematic.movements[("A", to)]
        used = unstoppable_time(12.5, min(movement.speed, 12.5), 4.5)
        (window,) = movement.signal.windows
        assert window == pytest.approx((0.0, 20.0 + used))
        assert plain.movements[("A", to)].signal.windows == ((0.0, 20.0),)
    assert kinematic.movements[("A", "T")].signal.windows[0][1] > kinematic.movements[("A", "S")].signal.windows[0][1]


def test_a_start_from_a_queue_at_a_red_costs_its_acceleration_after_the_line(tmp_path):
    """queue_starts: the n-th vehicle of a discharge from a red is ready at the end of the
    next link (u - v_n)^2 / 2au later than at once at u, v_n = sqrt(2a (n - 1) l_eff): 2.40 s
    for the first at 12.5 m/s and 2.6 m/s^2, 0.60 s for the second, none once v_n >= u; the
    platoon behind the first cannot pass it, so each arrives those 2.40 s later, while the
    crossings of the stop line do not move."""
    net = read_network(tee_net(tmp_path, [(50, "GG"), (10, "rr")]), L_EFF, TAU_J, 0.0, kinematics=(2.6, 4.5))
    queue = [Departure(f"v{k}", 45.0 + 0.5 * k, ("A", "S")) for k in range(6)]
    engines = [Engine(net, queue, TAU_F, REACTION, 0.0, accel=2.6, queue_starts=q) for q in (False, True)]
    runs = [engine.run(300) for engine in engines]
    assert exits(runs[0], "A") == pytest.approx(exits(runs[1], "A"))
    u = net.movements[("A", "S")].speed
    assert u == pytest.approx(12.5)
    lost = [max(0.0, u - math.sqrt(2 * 2.6 * n * L_EFF)) ** 2 / (2 * 2.6 * u) for n in range(6)]
    assert lost[:2] == pytest.approx([2.404, 0.602], abs=1e-3) and lost[-1] == 0.0
    ready = [v.ready for v in sorted(runs[1].visits["S"], key=lambda v: v.vehicle)]
    free = [v.ready for v in sorted(runs[0].visits["S"], key=lambda v: v.vehicle)]
    assert np.array(ready) - np.array(free) == pytest.approx(lost)
    assert np.array(runs[1].arrived) - np.array(runs[0].arrived) == pytest.approx([lost[0]] * 6)


def test_speed_factors_drive_each_vehicle_at_its_own_speed_and_a_fast_one_waits_behind_a_slow_one(tmp_path):
    """A vehicle with speed factor 0.5 needs twice its links' free time; one at 1.2 behind it
    on the one-lane link cannot pass it and leaves a tau_f after it. The scenario's draws
    follow each vType's normc(mean, dev, min, max) within its bounds, the same for the same
    seed; a vehicle with its own factor, or of a type without a spread, keeps its file's;
    lift reads them back from departures.csv only with ``speed_factors``."""
    from lift_bench.errors import UserError
    from lift_bench.models.lift_model import read_departures
    from lift_bench.scenarios.routes import read_vehicles, speed_factor, write_departures, write_speed_factors
    import xml.etree.ElementTree as ET

    net = lift_network(tee_net(tmp_path, [(100, "GG")]))
    w = net.links["A"].length / net.links["A"].speed
    slow = [Departure("s", 0.0, ("A", "S"), speed_factor=0.5)]
    assert exits(Engine(net, slow, TAU_F, REACTION, 0.0).run(300), "A") == pytest.approx([2 * w])
    both = slow + [Departure("f", 1.0, ("A", "S"), speed_factor=1.2)]
    assert exits(Engine(net, both, TAU_F, REACTION, 0.0).run(300), "A") == pytest.approx([2 * w, 2 * w + TAU_F])
    assert speed_factor(None) == (1.0, 0.1, 0.2, 2.0)
    assert speed_factor(ET.fromstring('<vType id="t" speedFactor="normc(1.1,0.2,0.9,1.3)"/>')) == (1.1, 0.2, 0.9, 1.3)
    assert speed_factor(ET.fromstring('<vType id="t" speedDev="0"/>'))[1] == 0.0

    def routes(seed: int) -> ET.Element:
        root = ET.fromstring('<routes><vType id="t" speedFactor="normc(1.1,0.2,0.9,1.3)"/>'
                             '<vType id="fixed" speedDev="0"/><vType id="u" speedFactor="uniform(0.8,1.2)"/>'
                             + "".join(f'<vehicle id="v{k}" type="t" depart="{k}"><route edges="A S"/></vehicle>'
                                       for k in range(2000))
                             + '<vehicle id="own" type="t" depart="2000" speedFactor="0.7"><route edges="A S"/></vehicle>'
                             '<vehicle id="none" type="fixed" depart="2001"><route edges="A S"/></vehicle>'
                             '<vehicle id="uniform" type="u" depart="2002"><route edges="A S"/></vehicle></routes>')
        write_speed_factors(root, seed)
        return root

    root = routes(7)
    drawn = np.array([float(el.get("speedFactor")) for el in root.findall("vehicle")[:2000]])
    assert drawn.min() >= 0.9 and drawn.max() <= 1.3 and 1.05 < drawn.mean() < 1.15 and drawn.std() > 0.1
    assert ET.tostring(routes(7)) == ET.tostring(root) and ET.tostring(routes(8)) != ET.tostring(root)
    assert root.find("vehicle[@id='own']").get("speedFactor") == "0.7"
    assert root.find("vehicle[@id='none']").get("speedFactor") is None
    assert root.find("vehicle[@id='uniform']").get("speedFactor") is None  # SUMO draws a uniform itself
    ET.ElementTree(root).write(tmp_path / "r.rou.xml")
    vehicles, _ = read_vehicles(tmp_path / "r.rou.xml")
    write_departures(vehicles, tmp_path / "departures.csv")
    read = read_departures(tmp_path / "departures.csv", speed_factors=True)
    assert [d.speed_factor for d in read[:2000]] == pytest.approx(drawn, abs=1e-9)
    assert [d.speed_factor for d in read[2000:]] == [0.7, 1.0, 1.0]
    assert {d.speed_factor for d in read_departures(tmp_path / "departures.csv")} == {1.0}
    assert all("speedFactor" in v.features for v in vehicles[:2001]) and "speedFactor" not in vehicles[2001].features
    assert vehicles[2002].features == ("speedDistribution",)  # SUMO's own draws: lift's notes say it drives 1
    root.find("vehicle[@id='own']").set("speedFactor", "-1")
    ET.ElementTree(root).write(tmp_path / "bad.rou.xml")
    with pytest.raises(UserError, match="speedFactor=-1 must be a positive number"):
        read_vehicles(tmp_path / "bad.rou.xml")


def test_lift_on_a_gap_test_sees_the_major_stream_micro_had_at_the_junction(tmp_path):
    """At 1 800 veh/h on one lane SUMO cannot insert the major vehicles as fast as they are
    due (at full speed no closer than about 2 s), so they queue at the source. The test's
    feed for LIFT and lwr departs each major vehicle so that it reaches the stop line when
    micro's did: LIFT's major exits from W are micro's crossings, where the scheduled
    departures put them seconds away."""
    import csv

    from lift_bench.calibration.junctions import MODELS, gap_acceptance
    from lift_bench.models import lift_model
    from lift_bench.presets import LiftParams, MicroParams
    from lift_bench.scenarios.common import BuiltScenario

    m = JunctionMovement("right", "minor", 13.89, 1, 9.0, 6.5)
    horizon = 900.0
    gap_acceptance(m, CAR, MicroParams(), tmp_path, 1, 1800.0, warmup=60.0, measured=horizon - 60.0)
    with open(tmp_path / "out" / "stays.csv") as fh:
        micro = {r["vehicle"]: float(r["out"]) for r in csv.DictReader(fh) if r["edge"] == "W" and r["out"]}
    lift = LiftParams(tau_f=1.4, tau_j=TAU_J)

    def spread(folder: Path) -> float:
        """The 5th to 95th percentile of how much later LIFT's major vehicles leave W than
        micro's cross its stop line (a constant: LIFT drives the edge's whole length on a
        0.25 s grid, micro's crossing is its front's)."""
        _, result, _, _ = lift_model.simulate(BuiltScenario("j", folder, horizon, 1), lift, horizon)
        ids = {k: d.id for k, d in enumerate(result.departures)}
        late = [v.exit - micro[ids[v.vehicle]] for v in result.visits["W"]
                if v.exit is not None and ids[v.vehicle] in micro and v.exit > 60.0]
        assert len(late) > 350
        return float(np.percentile(late, 95) - np.percentile(late, 5))

    assert spread(tmp_path / MODELS) <= 0.5
    assert spread(tmp_path) > 10.0  # micro's queue at the source, which LIFT's admission does not have


def test_calibrate_keeps_the_rule_lifts_own_runs_make_nearer_micro(tmp_path):
    """On right-minor test junctions fed a Poisson major stream, "micro's" capacities are
    LIFT's own with one of its fitted rules (the lag rule, the Harders gate with its least
    lag, the curve gate with it): ``choose_lift_rules`` runs LIFT with each and keeps that
    one (misfit 0), whichever the replays had chosen, and every other's misfit is larger."""
    from lift_bench.calibration.junctions import MODELS, _route_lines, major_routes, models_feed
    from lift_bench.calibration.model_runs import _minor_counts, choose_lift_rules
    from lift_bench.calibration.movements import MovementType, Row, Table, gap_folder
    from lift_bench.models import lift_model
    from lift_bench.presets import load_preset

    m = JunctionMovement("right", "minor", 13.89, 1, 9.03, 6.51)
    kind = MovementType("right", "minor", 1, 13.89, 1, 9.03, 6.51)
    flows, seeds, warmup, measured = (0.0, 600.0, 1200.0), [1], 100.0, 600.0
    horizon = warmup + measured
    routes = {"minor": "S Eout", **{f"major{arm}": edges for arm, edges in major_routes(m).items()}}
    rng = np.random.default_rng(2)
    for q in flows:
        majors = np.cumsum(rng.exponential(3600.0 / q, int(q))) if q else np.array([])
        departures = [(float(t), f"m{k}", "minor", 0) for k, t in enumerate(np.arange(0.0, horizon, 1.0))]
        departures += [(round(float(t), 2), f"W{k}", "majorW", 0) for k, t in enumerate(majors[majors < horizon])]
        departures.sort()
        folder = tmp_path / gap_folder(kind, q, 1)
        built = build(folder, m, CAR, _route_lines(routes, departures), None, horizon)
        crossings = {vid: t + 8.0 for t, vid, route, _ in departures if route != "minor"}
        models_feed(built, folder / MODELS, CAR, routes, departures, crossings)
    paper = load_preset("paper").for_scenario("corridor", "corridor")
    lift = dataclasses.replace(paper.lift, yielding=True)
    for truth in ("lag", "harders", "curve+lag"):
        row = Row(kind, lag_critical_gap=7.0, lag_follow_up=2.5, gate_critical_gap=9.0, gate_follow_up=2.5,
                  gate_min_lag=4.0, lift_rule="harders" if truth == "lag" else "lag",
                  lift_curve=((0.0, 1440.0), (600.0, 150.0), (1200.0, 60.0)))
        made = dataclasses.replace(lift, gaps=dataclasses.replace(lift.gaps, right=row.lift_gap(lift.gaps.right, truth)))
        counts = _minor_counts(row, lambda built: lift_model.simulate(built, made, horizon)[1], flows, tmp_path, seeds,
                               warmup, horizon)
        row.capacities = {q: counts[q][0] / measured * 3600.0 for q in flows}
        choose_lift_rules(Table([row], None, flows), lift, tmp_path, seeds, warmup, measured)
        assert row.lift_rule == truth and row.lift_misfits[truth] == pytest.approx(0.0, abs=1e-9)
        assert sorted(row.lift_misfits) == sorted(("lag", "harders", "curve", "curve+lag"))
        assert all(m > 0.02 for rule, m in row.lift_misfits.items() if rule != truth), row.lift_misfits
    # the preset takes the chosen curve gate: its curve, the gate's least lag
    from lift_bench.calibration.network_preset import gaps_of

    row.critical_gap, row.follow_up, row.approach_delay = 9.3, 2.5, 1.1
    right = gaps_of(Table([row], None, flows), lift.gaps, "lift").right
    assert (right.rule, right.min_lag, right.critical_gap) == ("curve", 4.0, 9.0) and right.validate() is None
    assert right.curve == [list(p) for p in row.lift_curve]


def test_a_run_says_where_one_queue_per_edge_holds_vehicles_that_other_lanes_would_pass(tmp_path):
    """A two-lane approach whose turns have lanes of their own gets the note that lwr keeps
    one queue per edge (SUMO's vehicles pass a waiting turner on another lane, and LIFT's
    pass one held yielding) and that neither model chooses lanes, or, with LIFT's lane
    queues, what LIFT does instead; a one-lane approach does not."""
    from lift_bench.models.lift.unmodelled import notes

    said = {}
    for lanes in (1, 2):
        m = JunctionMovement("left", "signalized", 13.89, lanes, 14.2, 8.0)
        net = build(tmp_path / f"lanes{lanes}", m, CAR, [], None, 100.0).net
        said[lanes] = [n for n in notes(net) if "one queue per edge" in n]
    assert not said[1]
    assert len(said[2]) == 1 and "lane 0: " in said[2][0] and "lane 1: " in said[2][0], said[2]
    assert "neither chooses lanes" in said[2][0]  # SUMO's strategic lane choice, which LIFT and lwr lack
    # with lane queues (calibrate's), lift's part says what it does instead, and its look-ahead
    (queued,) = [n for n in notes(net, lane_queues=(10.0, 2.0)) if "one queue per edge" in n]
    assert "lift queues such a movement in its own lanes" in queued and "10 s at the speed limit, x 2 leftwards" in queued
    assert "neither chooses lanes" not in queued


def test_a_vehicle_passes_a_waiting_turner_on_a_lane_the_turner_does_not_use(tmp_path):
    """Approach S at a permanent green: its left turn (a permissive green from the left lane
    only) yields to N's straight stream, a vehicle every 2 s until 60 s, so a turner at the
    head waits for the stream to end. A straight vehicle behind it may use the right lane too:
    on two lanes it crosses first, at its own time, as SUMO's would; on one lane it waits
    behind the turner (one FIFO queue, as before)."""
    from lift_bench.calibration.junctions import link_states

    crossed = {}
    for lanes in (1, 2):
        probe = turn_lane_net(tmp_path / f"probe{lanes}", lanes)
        state = link_states(probe, {("N", "Sout"), ("S", "Nout")}, {("S", "Wout")})
        net = read_network(turn_lane_net(tmp_path / f"lanes{lanes}", lanes, state), L_EFF, TAU_J, 0.0)
        assert net.movements[("S", "Wout")].right is not None and net.movements[("S", "Wout")].lanes == 1
        majors = [Departure(f"N{k}", 2.0 * k, ("N", "Sout")) for k in range(30)]
        minors = [Departure("turner", 10.0, ("S", "Wout")), Departure("straight", 11.0, ("S", "Nout"))]
        result = Engine(net, majors + minors, TAU_F, REACTION, 0.0, gaps=GAPS).run(300.0)
        crossed[lanes] = {v.vehicle: v.exit for v in result.visits["S"]}
    turner, straight = 30, 31  # departure indices: the majors first
    one, two = crossed[1], crossed[2]
    free = 200.0 / 13.89
    assert one[turner] > 60.0 and one[straight] > one[turner]  # one lane: behind the turner
    assert two[straight] == pytest.approx(11.0 + free, abs=0.3) and two[turner] > 60.0  # two lanes: past it
    assert two[turner] == pytest.approx(one[turner], abs=0.01)


def test_a_permissive_greens_gaps_are_its_lefts_however_many_rights_share_its_kind():
    """Wildau (SUMO's public scenarios) has 10 permissive rights and 9 permissive lefts; they
    share one kind of gaps, which the most common type fitted, so every permissive left took
    a right's (which yields to nothing in the test, critical gap 1.5 s) and hardly yielded.
    The left's test is the kind's: its fit is the preset's whatever the counts."""
    from lift_bench.calibration.movements import MovementType, Row, Table
    from lift_bench.calibration.network_preset import gaps_of
    from lift_bench.presets import load_preset

    def row(direction, count, gap):
        kind = MovementType(direction, "permissive", count, 13.89, 1, 15.0, 8.0)
        return Row(kind, capacities={0.0: 1400.0}, critical_gap=gap, follow_up=2.5, approach_delay=0.9,
                   lag_critical_gap=gap, lag_follow_up=2.5, lift_rule="lag")

    base = load_preset("paper").for_scenario("corridor", "corridor").lift.gaps
    for rights in (1, 10, 100):
        table = Table([row("right", rights, 1.5), row("left", 9, 6.1), row("straight", rights, 2.0)], None, (0.0,))
        for model in ("lift", "lwr"):
            assert gaps_of(table, base, model).permissive.critical_gap == 6.1, (rights, model)
