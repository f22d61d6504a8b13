"""Invariants of the LIFT engine on generated networks, demands and parameters (hypothesis)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lift_bench.models.lift import Departure, Engine

from .lift_nets import chain_net, corridor_net, grid_net, grid_routes, lift_network

HORIZON = 300.0


@pytest.fixture(scope="module")
def networks(tmp_path_factory):
    """Three small nets built with SUMO, each with its routes: lane drop, signals, grid."""
    root = tmp_path_factory.mktemp("nets")
    chain = chain_net(root / "chain", [("A", 60.0, 2), ("B", 30.0, 2), ("C", 20.0, 1), ("D", 50.0, 1)])
    corridor = corridor_net(
        root / "corridor", 3, 40, [("G", 15), ("y", 3), ("r", 22)],
        [("Gr", 15), ("yr", 3), ("rr", 2), ("rG", 15), ("ry", 3), ("rr", 2)],
        minor_junction=2, link_length=40.0, offset_step=7,
    )
    grid = grid_net(root / "grid")
    return [
        (chain, [("A", "B", "C", "D"), ("A", "B"), ("A",)]),
        (corridor, [("L1", "L2", "L3"), ("M", "L3"), ("L2", "L3")]),
        (grid, grid_routes(grid)),
    ]


params = st.fixed_dictionaries({
    "tau_f": st.floats(0.8, 2.5),
    "tau_j": st.floats(0.5, 2.0),
    "reaction": st.floats(0.0, 2.0),
    "dt": st.sampled_from([0.0, 0.1, 0.25, 0.5, 1.0]),
    "yellow_is_green": st.booleans(),
})
demand = st.lists(st.tuples(st.integers(0, 20), st.floats(0.0, 200.0)), min_size=1, max_size=80)


def simulate(networks, which, p, trips):
    net_file, routes = networks[which]
    network = lift_network(net_file, p["tau_j"], p["yellow_is_green"])
    deps = [Departure(f"v{i}", round(t, 2), routes[r % len(routes)]) for i, (r, t) in enumerate(trips)]
    return network, Engine(network, deps, p["tau_f"], p["reaction"], p["dt"]).run(HORIZON)


@settings(max_examples=210, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.integers(0, 2), p=params, trips=demand)
def test_engine_invariants(networks, which, p, trips):
    network, result = simulate(networks, which, p, trips)
    for lid, visits in result.visits.items():
        spec = network.links[lid]
        exited = [v for v in visits if v.exit is not None]
        # FIFO: vehicles leave a link in the order they entered it
        assert [v.exit_seq for v in exited] == sorted(v.exit_seq for v in exited)
        assert exited == visits[: len(exited)]
        # consecutive exits at least tau_f / n apart (the model's due times); each crossing
        # happens at the first step at or after its due time
        gaps = [b.exit_due - a.exit_due for a, b in zip(exited, exited[1:])]
        assert all(g >= p["tau_f"] / spec.lanes - 1e-9 for g in gaps)
        assert all(-1e-9 <= v.exit - v.exit_due < max(p["dt"], 1e-9) for v in exited)  # float noise
        # at every entry: the vehicles that fit, floor(S), are never exceeded, and the m-th
        # vehicle enters no earlier than kinematic-wave room allows (N_down(t - L/w) >= m - S,
        # the k-th exit's step spread over the headway before it) at the time it reaches the
        # link (after its movement's internal lane), never before that exit
        fit = math.floor(spec.storage + 1e-9)
        for m, v in enumerate(visits, start=1):
            on_link = sum(1 for u in visits if u.entry_seq < v.entry_seq and (u.exit_seq is None or u.exit_seq > v.entry_seq))
            assert on_link + 1 <= fit
            x = m - spec.storage
            if x > 1e-9:
                k = math.ceil(x - 1e-9)
                e_k = exited[k - 1].exit_due
                gap = e_k - exited[k - 2].exit_due if k >= 2 else p["tau_f"] / spec.lanes
                route = result.departures[v.vehicle].route
                delay = network.movements[(route[v.leg - 1], lid)].internal_time if v.leg else 0.0
                room = e_k + spec.space_tt - min(p["tau_f"] / spec.lanes, gap) * (k - x) - delay
                assert v.entry_due >= max(e_k, room) - 1e-6
        # nothing happens before it could: free travel, and only after the vehicle is there
        for v in exited:
            assert v.exit >= v.ready - 1e-9 >= v.entry_due - 1e-9
    # conservation: departed = arrived + on the network + waiting to enter
    departed = [d for d in result.departures if d.depart <= HORIZON]
    arrived = sum(1 for a in result.arrived if a is not None)
    on_network = sum(1 for e, a in zip(result.entered, result.arrived) if e is not None and a is None)
    waiting = sum(1 for d, e in zip(result.departures, result.entered) if e is None and d.depart <= HORIZON)
    assert len(departed) == arrived + on_network + waiting
    assert on_network == sum(1 for visits in result.visits.values() for v in visits if v.exit is None)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.integers(0, 2), p=params, trips=demand)
def test_same_input_same_output(networks, which, p, trips):
    _, first = simulate(networks, which, p, trips)
    _, second = simulate(networks, which, p, trips)
    assert first == second


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(p=params, trips=demand)
def test_no_exit_in_red(networks, p, trips):
    network, result = simulate(networks, 1, p, trips)
    for (a, b), movement in network.movements.items():
        if movement.signal is None:
            continue
        for v in result.visits[a]:
            route = result.departures[v.vehicle].route
            if v.exit is not None and v.leg + 1 < len(route) and route[v.leg + 1] == b:
                assert movement.signal.is_green(v.exit), (a, b, v.exit)
