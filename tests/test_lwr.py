"""The lwr model against analytic kinematic-wave answers, on networks built with netconvert."""

from __future__ import annotations

import numpy as np
import pytest

from lift_bench import edgedata, measures
from lift_bench.presets import LiftParams, MesoParams, MicroParams, ModelParams
from lift_bench.models import BASE_PERIOD, EDGEDATA, TRIPINFO, lwr_model
from lift_bench.models.lift import Departure
from lift_bench.models.lwr import LwrEngine
from lift_bench.models.lwr.output import moskowitz

from .lift_nets import L_EFF, built_scenario, chain_net, corridor_net, grid_net, grid_routes, lift_network

TAU_F, TAU_J = 1.67, 1.0


def simulate(network, deps, horizon, dt=1.0, tau_f=TAU_F):
    return LwrEngine(network, deps, tau_f, dt, horizon, record=True).run()


def test_free_flow_density_is_flow_over_speed(tmp_path):
    """Through lwr_model and its edgeData: 900 veh/h at 12.5 m/s is 20 veh/km, and Edie's
    flow is the demand."""
    net = chain_net(tmp_path, [("A", 500.0, 1), ("B", 500.0, 1)])
    deps = [Departure(f"v{k}", 0.5 + 4.0 * k, ("A", "B")) for k in range(450)]
    built = built_scenario(tmp_path, net, deps, 1800.0)
    params = ModelParams(micro=MicroParams(), meso=MesoParams(), lift=LiftParams(tau_f=TAU_F, tau_j=TAU_J))
    lwr_model.run(built, params, 1800.0, tmp_path / "out", progress=lambda t: None)
    series = measures.edge_series(edgedata.read(tmp_path / "out" / EDGEDATA),
                                  measures.edge_geometry(net), "lwr", BASE_PERIOD, 1800.0)
    steady = series[(series["begin"] >= 180) & (series["begin"] < 1740)]
    assert steady["density"].to_numpy() == pytest.approx(900 / 45.0, rel=1e-6)
    assert steady["flow"].to_numpy() == pytest.approx(900.0, rel=1e-6)
    assert (tmp_path / "out" / TRIPINFO).read_text().count("<tripinfo ") == 450


@pytest.fixture(scope="module")
def bottleneck(tmp_path_factory):
    """Six two-lane 100 m links A1..A6, a one-lane bottleneck B, an exit X; v 25 m/s."""
    edges = [(f"A{i}", 100.0, 2) for i in range(1, 7)] + [("B", 100.0, 1), ("X", 400.0, 1)]
    network = lift_network(chain_net(tmp_path_factory.mktemp("b"), edges, speed=25.0))
    route = tuple(e for e, _, _ in edges)
    deps = [Departure(f"v{k}", 0.5 + k, route) for k in range(600)]  # 3600 veh/h, one per step
    return network, simulate(network, deps, 700.0, tau_f=1.5)


def test_bottleneck_passes_its_capacity(bottleneck):
    network, result = bottleneck
    b = result.links["B"]
    assert b.capacity == pytest.approx(1 / 1.5)  # trapezoid: 1.5 s > tau_j + l_eff / v = 1.3 s
    steps = np.diff(b.down)
    congested = steps[200:550]  # the queue upstream lasts from about 30 s to past 600 s
    assert congested == pytest.approx(b.capacity * result.dt, rel=1e-9)


def test_queue_tail_moves_at_the_shock_speed(bottleneck):
    """q_A = 3600 veh/h meets C_B = 2400 veh/h: k_A = q_A / v, the queue's state is on the
    congested branch at C_B, k_U = k_j - C_B / w, and its tail moves at (q_A - C_B) / (k_A -
    k_U). Each A_i's outflow drops from q_A to C_B when the tail passes its downstream end."""
    network, result = bottleneck
    v, w = 25.0, L_EFF / TAU_J
    q_a, c_b = 1.0, 1 / 1.5  # veh/s
    k_a, k_u = q_a / v, 2 / L_EFF - c_b / w  # veh/m over two lanes
    shock = (q_a - c_b) / (k_a - k_u)
    assert shock == pytest.approx(-2.42, abs=0.01)
    links = [f"A{i}" for i in range(1, 7)]
    joins = [network.movements[(a, b)] for a, b in zip(links, links[1:])]  # A1->A2 .. A5->A6
    start = sum(network.links[a].length / v for a in links) + sum(m.internal_time for m in joins)
    distance = 0.0  # from the queue's head, A6's stop line, back to A_i's downstream end
    for i in range(6, 1, -1):
        flow = np.diff(result.links[f"A{i}"].down) / result.dt
        first = int(np.argmax(flow[int(start):] < q_a - 1e-6)) + int(start)
        expected = start + distance / -shock
        assert abs(first * result.dt - expected) <= result.dt, (i, first * result.dt, expected)
        distance += 100.0 + joins[i - 2].internal_length


@pytest.fixture(scope="module")
def signal_run(tmp_path_factory):
    """L1 -> J1 -> L2, J1 (main movement) green 0-40 s, red 40-60 s; 1 veh/s would oversaturate,
    so 1 vehicle every 3 s (1200 veh/h) arrives at L1."""
    net = corridor_net(tmp_path_factory.mktemp("s"), 2, 60, [("G", 60)], [("Gr", 40), ("rr", 20)])
    network = lift_network(net)
    deps = [Departure(f"v{k}", 0.5 + 3.0 * k, ("L1", "L2")) for k in range(100)]
    return network, simulate(network, deps, 300.0)


def test_signal_discharges_at_capacity_from_the_onset(signal_run):
    """LWR's signal solution at the stop line: nothing passes in red; in green the stop line
    passes at most C: D(t) = min(D(onset) + C (t - onset), min over onset <= s <= t of
    A(s) + C (t - s)), A the free-flow arrivals at the stop line."""
    network, result = signal_run
    l1 = result.links["L1"]
    dt = result.dt
    steps = np.arange(len(l1.down)) * dt
    arrivals = np.interp(steps - l1.spec.length / l1.spec.speed, steps, l1.upstream, left=0.0)
    for cycle in (1, 2, 3):
        red_from, onset = 60.0 * cycle - 20.0, 60.0 * cycle
        red = (steps >= red_from) & (steps <= onset)
        assert np.ptp(l1.down[red]) == pytest.approx(0.0, abs=1e-9)
        green = (steps >= onset) & (steps <= onset + 40.0)
        k_on = int(round(onset / dt))
        times, a = steps[green], arrivals[green]
        envelope = [min(a[: j + 1] + l1.capacity * (times[j] - times[: j + 1])) for j in range(len(times))]
        expected = np.minimum(l1.down[k_on] + l1.capacity * (times - onset), envelope)
        assert l1.down[green] == pytest.approx(expected, abs=1e-9)
        assert l1.down[k_on + 10] - l1.down[k_on] == pytest.approx(10 * l1.capacity * dt)  # the queue discharges at C


def test_signal_queue_length_is_the_lwr_solution(signal_run):
    """At the end of the red, q r vehicles stand at jam density behind the stop line; the tail
    moved at q / (k_j - k_a): 20 s * 3.125 m/s = 62.5 m (within one vehicle's spacing)."""
    _, result = signal_run
    l1 = result.links["L1"]
    q, k_j, v = 1 / 3.0, 1 / L_EFF, 12.5
    expected = 20.0 * q / (k_j - q / v)
    assert expected == pytest.approx(62.5)
    x = np.linspace(0.0, l1.spec.length, 1101)
    for onset in (120.0, 180.0):
        n = moskowitz(l1, x, onset, result.dt, k_j)
        density = -np.gradient(n, x)
        jammed = x[density > 0.9 * k_j]
        assert abs((l1.spec.length - jammed.min()) - expected) <= L_EFF


def test_conservation_on_a_grid_at_every_step(tmp_path):
    """Merges, diverges, turns and signals: at every step the departed vehicles are queued,
    on a link (whose route composition matches its curves) or gone; each arrival completes."""
    net = grid_net(tmp_path)
    network = lift_network(net)
    routes = grid_routes(net)
    deps = [Departure(f"v{k}", 0.7 * k, routes[k % len(routes)]) for k in range(600)]
    engine = LwrEngine(network, deps, TAU_F, 1.0, 900.0)
    while engine.k < engine.steps:
        engine.step()
        now = engine.k * engine.dt
        departed = sum(1 for d in deps if d.depart <= now + 1e-9)
        assert engine.queued() + engine.on_network() + engine.left_network() == pytest.approx(departed, abs=1e-6)
        if engine.k % 50 == 0:
            for i, lid in enumerate(engine.ids):
                assert engine.on_link(lid) == pytest.approx(engine.stored(lid), abs=1e-6)
                assert engine.stored(lid) <= engine.storage[i] + 1e-6
                assert engine.storage[i] == network.links[lid].storage  # no link of this grid is that short
    result = engine.result()
    finished = sum(a is not None for a in result.arrived)
    partly = sum(1 for part in engine._left if 1e-9 < part < 1 - 1e-9)  # fluid: a vehicle may be half out
    assert finished <= engine.left_network() + 1e-6 <= finished + partly + 1e-6
    assert finished > 400


def test_point_queue_keeps_every_vehicle(tmp_path):
    """Demand far above what the entry link receives: nothing is lost, the point queue holds it."""
    network = lift_network(chain_net(tmp_path, [("A", 50.0, 1), ("B", 50.0, 1)]))
    deps = [Departure(f"v{k}", 0.1 * k, ("A", "B")) for k in range(2000)]
    engine = LwrEngine(network, deps, TAU_F, 1.0, 600.0)
    while engine.k < engine.steps:
        engine.step()
        departed = sum(1 for d in deps if d.depart <= engine.k + 1e-9)
        assert engine.queued() + engine.on_network() + engine.left_network() == pytest.approx(departed, abs=1e-6)
    assert engine.queued() > 1000
    inserted = [t for t in engine.result().inserted if t is not None]
    assert len(inserted) == pytest.approx(engine.left_network() + engine.on_network(), abs=1.0)
