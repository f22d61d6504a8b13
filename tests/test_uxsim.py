"""UXsim as a peer model: on real SUMO networks, its capacity, its signals, its measures
against UXsim's own analyzer, and a run of the corridor beside the other models."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pyarrow.parquet as pq
import pytest

from lift_bench.models import BASE_PERIOD, EDGEDATA, STAYS, STAYS_PARQUET, TRIPINFO
from lift_bench.models.lift import Departure
from lift_bench.presets import LiftParams, MesoParams, MicroParams, ModelParams, UxsimParams

from .conftest import ROOT, liftbench
from .lift_nets import L_EFF, built_scenario, chain_net, cross_net, tee_net

pytest.importorskip("uxsim", reason='UXsim is an optional extra: pip install -e ".[peers]"')

from lift_bench.models import uxsim_measures, uxsim_model, uxsim_network  # noqa: E402  (need uxsim below)

TAU_J = 1.0


def params(tau_f: float, core: str = "python") -> ModelParams:
    return ModelParams(micro=MicroParams(), meso=MesoParams(), lift=LiftParams(tau_f=tau_f, tau_j=TAU_J),
                       uxsim=UxsimParams(core=core))


def edge_counts(folder, edge: str, begin: float, end: float, field: str) -> int:
    rows = pq.read_table(folder / EDGEDATA).to_pandas()
    rows = rows[(rows["edge_id"] == edge) & (rows["interval_begin"] >= begin) & (rows["interval_end"] <= end)]
    return int(rows[f"edge_{field}"].sum())


@pytest.mark.parametrize("lanes,tau_f", [(1, L_EFF / 12.5 + TAU_J), (2, L_EFF / 12.5 + TAU_J), (1, 1.8)])
def test_a_link_fed_above_capacity_passes_its_capacity(tmp_path, lanes, tau_f):
    """A 1.2 km link fed at 2880 veh/h per lane: in steady state it passes UXsim's documented
    capacity u w k_j / (u + w) per lane (2250 veh/h at 12.5 m/s, w = l_eff / tau_j), or
    lanes / tau_f where LIFT's tau_f is the longer headway."""
    net = chain_net(tmp_path, [("A", 1200.0, lanes), ("B", 300.0, lanes)])
    deps = [Departure(f"v{k}", 0.5 + 1.25 * k / lanes, ("A", "B")) for k in range(960 * lanes)]
    built = built_scenario(tmp_path, net, deps, 1200.0)
    uxsim_model.run(built, params(tau_f), 1200.0, tmp_path / "out", progress=lambda t: None)
    u, w, kappa = 12.5, L_EFF / TAU_J, 1 / L_EFF
    documented = lanes * u * w * kappa / (u + w)
    expected = min(documented, lanes / tau_f)
    passed = edge_counts(tmp_path / "out", "A", 300.0, 1200.0, "left")
    assert passed / 900.0 == pytest.approx(expected, rel=0.01), (passed, expected * 900)


def test_two_phases_serve_their_green_shares(tmp_path):
    """W->E green 20 s, S->N green 30 s, yellows 3 s (red for UXsim without yellow_is_green):
    both approaches saturated, each serves capacity x its green per cycle, and UXsim's node
    spends each phase's duration in it."""
    plan = [(20, "Gr"), (3, "yr"), (30, "rG"), (3, "ry")]
    net = cross_net(tmp_path, plan)
    # 1800 veh/h each, above what either green serves
    deps = sorted([Departure(f"w{k}", 0.5 + 2 * k, ("W", "E")) for k in range(600)]
                  + [Departure(f"s{k}", 0.7 + 2 * k, ("S", "N")) for k in range(600)], key=lambda d: d.depart)
    built = built_scenario(tmp_path, net, deps, 1200.0)
    p = params(L_EFF / 12.5 + TAU_J)
    world, _, layout, _, _ = uxsim_model.simulate(built, p, 1200.0)
    node = next(n for n in world.NODES if n.name == "J")
    log = np.asarray(node.signal_log)
    cycle = sum(d for d, _ in plan)
    shares = [np.mean(log == i) for i in range(len(plan))]
    assert shares == pytest.approx([d / cycle for d, _ in plan], abs=1 / cycle)
    assert layout.links["W"].signal_group == (0,) and layout.links["S"].signal_group == (2,)
    uxsim_model.run(built, p, 1200.0, tmp_path / "out", progress=lambda t: None)
    cycles = (1200.0 - 300.0) / cycle
    for edge, green in (("W", 20), ("S", 30)):
        served = edge_counts(tmp_path / "out", edge, 300.0, 1200.0, "left") / cycles
        assert served == pytest.approx(green / (L_EFF / 12.5 + TAU_J), abs=1.0), edge


@pytest.mark.parametrize("to_s,to_t,main,phase", [(3, 1, "S", 0), (1, 3, "T", 1)])
def test_a_movement_level_plan_runs_its_main_movements_green(tmp_path, to_s, to_t, main, phase):
    """A's straight movement to S is green in phase 0, its turn to T in phase 1: UXsim
    signals the whole link A by the movement most routes take, says so in the run's notes,
    and serves A's vehicles only in that phase's green."""
    net = tee_net(tmp_path, [(20, "Gr"), (20, "rG")])
    deps = [Departure(f"s{k}", 1.0 + 2 * k, ("A", "S")) for k in range(to_s)]
    deps += [Departure(f"t{k}", 2.0 + 2 * k, ("A", "T")) for k in range(to_t)]
    built = built_scenario(tmp_path, net, deps, 240.0)
    notes, facts = uxsim_model.describe(built, params(1.67))
    assert facts["main_movement_signals"] == {"A": main}
    assert any("signalled by its main movement's green" in n and "A (as ->" + main + ")" in n for n in notes)
    network, layout, _ = uxsim_model._planned(built, params(1.67))
    assert layout.links["A"].signal_group == (phase,)
    uxsim_model.run(built, params(1.67), 240.0, tmp_path / "out", progress=lambda t: None)
    out_times = [float(line.split(",")[3]) for line in (tmp_path / "out" / STAYS).read_text().splitlines()[1:]
                 if line.split(",")[1] == "A" and line.split(",")[3]]
    assert len(out_times) == to_s + to_t
    assert all(20 * phase <= t % 40 < 20 * (phase + 1) + TAU_J for t in out_times), out_times


@pytest.fixture(scope="module")
def corridor_uxsim(tmp_path_factory):
    out = tmp_path_factory.mktemp("uxsim")
    proc = liftbench("run", "corridor", "--models", "micro,lift,uxsim", "--horizon", "1800", "--out", str(out),
                     "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return (out / "corridor" / "latest").resolve()


def test_uxsim_measures_agree_with_its_own_analyzer(corridor_uxsim, tmp_path):
    """Per link, the vehicles our edgeData has coming onto and leaving it are UXsim's own
    cumulative counts (its analyzer's traffic volume and vehicles remaining), its time on
    the link is UXsim's count of the vehicles on it less the lead-in's free flow, and
    tripinfo's completed trips are its analyzer's."""
    from lift_bench.evaluate import Run
    from lift_bench.presets import load_preset
    from lift_bench.scenarios import BuiltScenario

    run = Run.load(corridor_uxsim)
    built = BuiltScenario("corridor", corridor_uxsim / "scenario", 1800.0, run.manifest["seed"])
    world, _, layout, _, _ = uxsim_model.simulate(built, load_preset("paper").for_scenario("corridor"), 1800.0)
    links = world.analyzer.link_to_pandas().set_index("link")
    folder = corridor_uxsim / "uxsim"
    for edge, row in links.iterrows():
        came = edge_counts(folder, edge, 0, 1800, "departed") + edge_counts(folder, edge, 0, 1800, "entered")
        left = edge_counts(folder, edge, 0, 1800, "left") + edge_counts(folder, edge, 0, 1800, "arrived")
        assert left == row["traffic_volume"] and came - left == row["vehicles_remain"], edge
    # time on each link: UXsim's own count of the vehicles on it (cum_arrival - cum_departure)
    # at every step, where the link has no lead-in (the junction's internal lane, which is
    # not the edge's), less where it has one; a trip that ends on the link leaves UXsim's
    # count up to one step before its last logged step
    rows = pq.read_table(folder / EDGEDATA).to_pandas()
    edgedata = rows.groupby(rows["edge_id"].astype(str))["edge_sampledSeconds"].sum().to_dict()
    checked = 0
    for link in world.LINKS:
        on_link = float(np.sum(np.asarray(link.cum_arrival) - np.asarray(link.cum_departure))) * world.DELTAT
        lead = layout.links[link.name].lead_in
        excluded = on_link - edgedata[link.name]
        ended = edge_counts(folder, link.name, 0, 1800, "arrived")
        assert excluded >= -ended * world.DELTAT - 1e-6, (link.name, excluded)
        if lead == 0:
            assert excluded <= 1e-6, (link.name, excluded)
            checked += 1
    assert checked >= 2  # the corridor's entry links L0 and M
    world.analyzer.basic_analysis()
    trips = list(ET.parse(folder / TRIPINFO).iter("tripinfo"))
    assert sum(float(t.get("arrival")) >= 0 for t in trips) == world.analyzer.trip_completed
    assert (folder / STAYS_PARQUET).stat().st_size > 0


def test_uxsim_runs_beside_the_other_models(corridor_uxsim):
    proc = liftbench("compare", str(corridor_uxsim), "--agg", "300")
    assert proc.returncode == 0, proc.stderr
    assert "uxsim" in proc.stdout


def test_without_the_extra_uxsim_is_a_one_line_error(tmp_path):
    """With UXsim hidden from the interpreter: --models uxsim fails in one line naming the
    extra, and the default models leave it out."""
    hide = ("import sys, importlib.util as u; find = u.find_spec; "
            "u.find_spec = lambda name, *a: None if name == 'uxsim' else find(name, *a); "
            "sys.argv = ['liftbench'] + sys.argv[1:]; from lift_bench.cli import main; sys.exit(main())")
    proc = subprocess.run([sys.executable, "-c", hide, "run", "corridor", "--models", "lift,uxsim", "--horizon",
                           "60", "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and 'pip install -e ".[peers]"' in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "corridor").exists()
    listed = subprocess.run([sys.executable, "-c", hide, "run", "--help"], capture_output=True, text=True, cwd=ROOT)
    models = " ".join(listed.stdout.split()).split("--models MODELS")[1].split("--horizon")[0]
    assert "lift,lwr]" in models and "uxsim" not in models, models


def test_the_cpp_core_runs_the_same_scenario(tmp_path):
    net = chain_net(tmp_path, [("A", 600.0, 1), ("B", 300.0, 1)])
    deps = [Departure(f"v{k}", 0.5 + 2 * k, ("A", "B")) for k in range(300)]
    built = built_scenario(tmp_path, net, deps, 900.0)
    for core in ("python", "cpp"):
        uxsim_model.run(built, dataclasses.replace(params(1.67), uxsim=UxsimParams(core=core)), 900.0,
                        tmp_path / core, progress=lambda t: None)
    for field in ("entered", "left"):
        assert edge_counts(tmp_path / "cpp", "B", 0, 900, field) == edge_counts(tmp_path / "python", "B", 0, 900, field)
    assert BASE_PERIOD == 60.0


def test_a_vehicle_is_on_the_edge_once_its_front_is_past_the_lead_in():
    """One vehicle through a 50 m edge behind an 8.4 m internal lane at 35 m/s, logged at
    0 m and 35 m of the 58.4 m link: the first step counts from where it passes 8.4 m
    (26.6 of its 35 m), the second whole (it reaches the end and leaves); it drives the
    edge's 50 m. Standing in the lead-in is not on the edge."""
    from types import SimpleNamespace

    network = SimpleNamespace(links={"B": SimpleNamespace(length=50.0, speed=35.0)})
    layout = uxsim_network.Plan(nodes={}, links={"B": uxsim_network.PeerLink("B", "a", "b", 8.4, ())})

    def sums(x, v, arrived):
        n = len(x)
        logs = uxsim_measures.Logs([[("B", 0.0, float(n) if arrived else None)]], [float(n) if arrived else None],
                                np.zeros(n, np.int64), np.arange(n, dtype=float), np.zeros(n, np.int64),
                                np.array(x), np.array(v))
        tables, _ = uxsim_measures.edge_sums(logs, network, layout, 1.0, 60.0, 60.0)
        return tables["B"][0][:3]

    sampled, distance, waiting = sums([0.0, 35.0], [35.0, 35.0], True)
    assert sampled == pytest.approx(26.6 / 35 + 1.0) and distance == pytest.approx(50.0) and waiting == 0
    sampled, distance, waiting = sums([0.0, 0.0, 5.0], [0.0, 0.0, 5.0], False)  # held in the lead-in
    assert sampled == 0 and distance == 0 and waiting == 0
