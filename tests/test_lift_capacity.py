"""LIFT keeps its capacity on any link length: the property behind the real-valued storage."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lift_bench.models.lift import Departure, Engine

from .lift_nets import L_EFF, chain_net, lift_network

WINDOW = (200.0, 800.0)  # a steady window after the feeder's queue has formed


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    length=st.floats(7.5, 300.0),
    lanes=st.integers(1, 3),
    speed=st.sampled_from([12.5, 22.0, 35.0]),
    tau_j=st.floats(0.8, 1.2),
    slack=st.floats(0.0, 0.5),
    dt=st.sampled_from([0.0, 0.25]),
)
def test_a_link_fed_at_capacity_passes_lanes_over_tau_f(tmp_path_factory, length, lanes, speed, tau_j, slack, dt):
    """Link B (the property's random link) behind a long feeder A with as many lanes, its
    route ending on B (a free exit), A's point queue always full: B passes lanes / tau_f
    (tau_f at or above the triangle's l_eff / v + tau_j) within one vehicle per 100 s."""
    tau_f = L_EFF / speed + tau_j + slack
    net = chain_net(tmp_path_factory.mktemp("cap"), [("A", 400.0, lanes), ("B", round(length, 2), lanes)], speed=speed)
    network = lift_network(net, tau_j)
    demand = int(900 * lanes / tau_f) + 50
    deps = [Departure(f"v{k}", 0.0, ("A", "B")) for k in range(demand)]
    result = Engine(network, deps, tau_f, 1.0, dt).run(WINDOW[1] + 10)
    passed = sum(1 for v in result.visits["B"] if v.exit is not None and WINDOW[0] <= v.exit < WINDOW[1])
    expected = (WINDOW[1] - WINDOW[0]) * lanes / tau_f
    assert abs(passed - expected) <= (WINDOW[1] - WINDOW[0]) / 100, (passed, expected, network.links["B"].storage)
