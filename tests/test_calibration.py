"""Calibration: estimators against synthetic data with a known answer, and a real short run."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml

from lift_bench import schema
from lift_bench.calibration import estimators as est
from lift_bench.calibration import merge
from lift_bench.calibration.derive import derive, measure
from lift_bench.presets import MicroParams, load_preset
from lift_bench.scenarios import build, load_scenario

from .conftest import liftbench

HEADWAY, INTERCEPT, WAVE = 1.8, 2.5, 6.0  # s, s, m/s


def synthetic_greens(n_greens=20, per_green=13, noise=0.05, seed=1):
    """Crossings on the line INTERCEPT + (k - 1) * HEADWAY, the first three vehicles slower
    (start-up), with gaussian noise; starts on distance / WAVE."""
    rng = np.random.default_rng(seed)
    greens = []
    for i in range(n_greens):
        onset = 100.0 * i
        k = np.arange(per_green)
        startup = np.array([-1.5, 0.6, 0.3] + [0.0] * (per_green - 3))
        crossings = onset + INTERCEPT + k * HEADWAY + startup + rng.normal(0, noise, per_green)
        distances = 7.5 * np.arange(20) + 1.0
        starts = onset + 0.2 + distances / WAVE + rng.normal(0, noise, 20)
        greens.append(est.Green(onset=onset, green=22.0, crossings=list(crossings), queued=list(crossings),
                                starts=list(zip(distances, starts))))
    return greens


def test_estimators_recover_known_headway_intercept_and_wave():
    greens = synthetic_greens()
    headway = est.saturation_headway(greens, skip=4)
    assert headway.mean == pytest.approx(HEADWAY, abs=0.02)
    assert headway.std == pytest.approx(np.sqrt(2) * 0.05, rel=0.25)  # difference of two noises
    assert est.saturation_intercept(greens, headway.mean).mean == pytest.approx(INTERCEPT, abs=0.1)
    assert est.startup_lost_time(greens).mean == pytest.approx(INTERCEPT - 1.5, abs=0.05)
    spread, pooled, intercept = est.wave_speed(greens)
    assert pooled == pytest.approx(WAVE, rel=0.01)
    assert spread.mean == pytest.approx(WAVE, rel=0.02) and spread.n == 20
    assert intercept == pytest.approx(0.2, abs=0.05)
    assert est.vehicles_per_green(greens).mean == 13


def test_the_recovery_share_from_mixed_discharges_by_hand():
    """Two greens, a turner every fourth vehicle, straight vehicles 1.5 s apart plus 0.4 /
    0.2 / 0.1 s at 1 / 2 / 3 behind a turner: those excesses (from the skip-th vehicle on,
    and not across a gap of 4 s or more), and the share 0.5 they fit."""
    from lift_bench.calibration.estimators import behind_turner_excess, recovery_share

    def green(onset):
        t, out, extra = onset, [], {1: 0.4, 2: 0.2, 3: 0.1}
        for i in range(16):
            turner = i % 4 == 0
            t += 2.0 if turner else 1.5 + extra[i % 4]
            out.append((t, turner))
        out.append((t + 9.0, False))  # after a gap: not in the discharge
        return onset, out

    excess = behind_turner_excess([green(0.0), green(100.0)], 1.5, 4, skip=4)
    assert excess == pytest.approx({1: 0.4, 2: 0.2, 3: 0.1})
    # a straight vehicle out of the scheduled order (a fifth after a turner, every fourth turning) is not counted
    late = (200.0, green(200.0)[1][:16] + [(green(200.0)[1][15][0] + 1.5, False), (green(200.0)[1][15][0] + 3.0, False)])
    assert behind_turner_excess([green(0.0), green(100.0), late], 1.5, 4, skip=4) == pytest.approx(excess)
    assert 4 in behind_turner_excess([late], 1.5, 8, skip=4)
    assert recovery_share(excess) == pytest.approx(0.5, abs=0.01)
    assert recovery_share({1: -0.1, 2: 0.0}) == 0.0
    # no headway right behind the turner inside a discharge: fitted from the nearest measured
    assert recovery_share({2: 0.4, 3: 0.2, 4: 0.1}) == pytest.approx(0.5, abs=0.01)
    assert recovery_share({}) == 0.0


def test_yellow_use_counts_crossings_after_the_green():
    # per green 13 crossings; the 12th and 13th come after 22 s: 2.5 + 11 * 1.8 = 22.3
    used, latest = est.yellow_use(synthetic_greens(noise=0.0))
    assert used.mean == 2 and latest == pytest.approx(2.5 + 12 * 1.8 - 22.0)


def test_served_per_green_by_hand():
    assert est.served_per_green(22, 1.0, 1.67) == 13  # 1 + 12 * 1.67 = 21.04 < 22
    assert est.served_per_green(25, 2.743, 1.613) == 14
    assert est.served_per_green(22, 2.743, 1.613) == 12
    assert est.served_per_green(1.0, 2.0, 1.6) == 0


def test_standing_queue_geometry():
    offset, spacing = est.standing_queue(synthetic_greens())
    assert offset.mean == pytest.approx(1.0) and spacing.mean == pytest.approx(7.5)


def test_derive_parameters_from_measurements():
    measured = measure(synthetic_greens(noise=0.0), skip=4)
    base = load_preset("paper").for_scenario("corridor")
    params, reasons = derive(measured, base, effective_length=7.5, speed=12.5, green=22.0, yellow=3.0,
                             meso_served=15.0)
    assert params.lift.tau_f == pytest.approx(HEADWAY, abs=1e-3)
    assert params.lift.tau_j == pytest.approx(7.5 / WAVE, abs=1e-3)
    assert params.lift.reaction == pytest.approx(INTERCEPT - 1.5, abs=1e-3)  # the first vehicle's
    assert params.lift.stop_offset == pytest.approx(1.0)
    # LIFT serves 1 + floor(21 / 1.8) = 12 in 22 s and 1 + floor(24 / 1.8) = 14 in 25 s; micro
    # serves 13: a tie, and the yellow only counts when it is strictly closer
    assert params.lift.yellow_is_green is False and "13.00 per green" in reasons["yellow_is_green"]
    # MESO passed 15 vehicles at 1.8 s = 27 s a cycle; 13 vehicles in 27 s: 2.077 s, net 1.477
    assert params.meso.tauff == params.meso.taufj == params.meso.taujf == pytest.approx(27 / 13 - 0.6, abs=1e-3)
    assert params.meso.taujj == params.lift.tau_j
    assert params.micro == base.micro


def test_yellow_counts_when_it_brings_lift_closer_to_micro():
    greens = synthetic_greens(noise=0.0)
    for g in greens:  # micro serves 14: 1 + floor(24 / 1.8) = 14 with the yellow, 12 without
        g.crossings.append(g.crossings[-1] + HEADWAY)
    params, _ = derive(measure(greens), load_preset("paper").for_scenario("corridor"), 7.5, 12.5, 22.0, 3.0, 15.0)
    assert params.lift.yellow_is_green is True


def test_calibrate_writes_a_preset_that_loads_and_runs(tmp_path):
    preset = tmp_path / "corridor-test.yaml"
    proc = liftbench("calibrate", "corridor", "--cycles", "4", "--seeds", "1", "--out", str(preset),
                     "--figures", str(tmp_path / "fig"))
    assert proc.returncode == 0, proc.stderr
    assert "lift tau_f" in proc.stdout and "measured: start-up wave speed w" in proc.stdout
    assert (tmp_path / "fig" / "corridor" / "calibration.png").stat().st_size > 0
    loaded = load_preset(preset)
    params = loaded.for_scenario("corridor")
    measured = loaded.provenance["measured"]
    assert loaded.provenance["micro"]["sigma"] == 0.0 and "1.28" in loaded.provenance["sumo"]
    assert params.lift.tau_f == pytest.approx(measured["saturation_headway"]["mean"], abs=1e-3)
    assert params.lift.tau_j == pytest.approx(7.5 / measured["wave_speed_pooled"], abs=2e-3)
    assert 1.2 < params.lift.tau_f < 2.5 and 3 < measured["wave_speed_pooled"] < 15  # a real discharge
    assert params.lift.reaction == pytest.approx(measured["first_lost_time"]["mean"], abs=1e-3)
    assert measured["jam_spacing"]["mean"] == pytest.approx(7.5, abs=0.01)  # length + minGap
    text = yaml.safe_load(preset.read_text())
    assert set(text) == {"provenance", "corridor"}
    run = liftbench("run", "corridor", "--params", str(preset), "--models", "lift,meso", "--horizon", "300",
                    "--out", str(tmp_path / "res"), "--no-progress")
    assert run.returncode == 0, run.stderr
    manifest = yaml.safe_load((tmp_path / "res" / "corridor" / "latest" / "manifest.json").read_text())
    assert manifest["params"]["lift"]["tau_f"] == params.lift.tau_f
    # the run's own FD comes from what the run recorded: its preset file's stem names no preset
    fd = liftbench("fd", str(tmp_path / "res" / "corridor" / "latest"), "--edges", "L1", "--models", "lift")
    assert fd.returncode == 0, fd.stderr
    (table,) = (tmp_path / "res" / "corridor" / "latest").glob("fd-*/fd_metrics.csv")
    capacity = float(table.read_text().splitlines()[1].split(",")[2])
    assert capacity * params.lift.tau_f / 3600.0 == pytest.approx(round(capacity * params.lift.tau_f / 3600.0), abs=1e-3)
    assert capacity != pytest.approx(round(capacity * 1.67 / 3600.0) * 3600.0 / 1.67, abs=1.0)  # not the paper's


def test_calibrate_motorway_bottleneck(tmp_path):
    preset = tmp_path / "lanedrop-test.yaml"
    proc = liftbench("calibrate", "lanedrop", "--cycles", "2", "--seeds", "1", "--out", str(preset),
                     "--figures", str(tmp_path / "fig"))
    assert proc.returncode == 0, proc.stderr
    params = load_preset(preset).for_scenario("lanedrop")
    assert params.lift.yellow_is_green is False
    # Krauss at 35 m/s in steady discharge: tau + l_eff / v = 1 + 7.5 / 35 = 1.214 s
    assert params.lift.tau_f == pytest.approx(1.214, abs=0.05)
    assert params.meso.tauff == pytest.approx(params.lift.tau_f - 7.5 / 35, abs=1e-3)
    # micro's merge: the safe setting of the search with the highest discharge is the preset's
    # micro, and it merges at 90 % of the bottleneck's lanes / tau_f at least (the paper's: ~57 %)
    trials = load_preset(preset).provenance["merge"]["trials"]
    assert len(trials) == len(merge.CANDIDATES)
    safe = [t for t in trials if t["collisions"] == 0 and t["emergency_brakings"] == 0]
    best = max(t["discharge_veh_h"] for t in safe)
    chosen = next(t for t in safe if t["discharge_veh_h"] >= 0.99 * best)
    assert (params.micro.action_step, params.micro.lane_change) == (chosen["action_step"], chosen["lane_change"])
    assert chosen["discharge_veh_h"] >= 0.9 * 3600 / params.lift.tau_f
    assert trials[0]["action_step"] == 1.0 and not trials[0]["lane_change"]
    assert trials[0]["discharge_veh_h"] < 0.7 * 3600 / params.lift.tau_f  # the paper's micro: the open question
    assert (tmp_path / "fig" / "lanedrop" / "merge.png").is_file()


def test_micro_drives_with_the_presets_lane_change_parameters(tmp_path):
    """SUMO reads them off the route file's vehicle types (libsumo's vehicle types do not pass
    them on): a vehicle on the road has them; without any, the scenario's file itself."""
    from lift_bench.models.micro import lane_change_routes
    from lift_bench.workers import in_fresh_process

    built = build(load_scenario("lanedrop"), tmp_path / "b")
    micro = MicroParams(lane_change={"lcCooperative": 0.5, "lcAssertive": 2.0})
    assert lane_change_routes(built.routes, MicroParams(), tmp_path / "plain") == built.routes
    routes = lane_change_routes(built.routes, micro, tmp_path / "lc")
    assert routes.parent == tmp_path / "lc" and built.routes.read_bytes() != routes.read_bytes()
    seen = in_fresh_process(_lane_change_of_first_vehicle, built.net, routes)
    assert seen == {"lcCooperative": 0.5, "lcAssertive": 2.0}
    # a route file without any vehicle type (an imported city's trips): SUMO's default type gets them
    bare = tmp_path / "bare.rou.xml"
    bare.write_text('<routes><vehicle id="v" depart="0"><route edges="E0 E1 E2 B X"/></vehicle></routes>')
    routes = lane_change_routes(bare, micro, tmp_path / "bare")
    assert in_fresh_process(_lane_change_of_first_vehicle, built.net, routes) == seen


def _lane_change_of_first_vehicle(net, routes) -> dict:
    import libsumo

    from lift_bench.sumo_tools import binary

    libsumo.start([binary("sumo"), "-n", str(net), "-r", str(routes), "--no-step-log", "true", "--end", "30"])
    try:
        while not libsumo.vehicle.getIDList():
            libsumo.simulationStep()
        vehicle = libsumo.vehicle.getIDList()[0]
        return {k: float(libsumo.vehicle.getParameter(vehicle, f"laneChangeModel.{k}"))
                for k in ("lcCooperative", "lcAssertive")}
    finally:
        libsumo.close()


@pytest.mark.parametrize("args,message", [(["--seeds", "0"], "--seeds 0: must be >= 1"),
                                          (["--sigma", "2"], "--sigma 2: must be in [0, 1]"),
                                              (["--cycles", "0"], "--cycles 0: must be in [1, 1000]")])
def test_calibrate_bad_input(tmp_path, args, message):
    proc = liftbench("calibrate", "corridor", *args, "--out", str(tmp_path / "p.yaml"))
    assert proc.returncode == 2 and message in proc.stderr
    assert not (tmp_path / "p.yaml").exists()


def test_params_calibrated_finds_the_scenario_preset():
    preset = load_preset("calibrated", "corridor")
    assert preset.source == "corridor-calibrated.yaml"
    assert preset.for_scenario("corridor").lift.tau_f > 0


def _default_grid(folder):
    """A 3x3 netgenerate grid with netconvert's default signals (left turns on a permissive
    green against the opposite straight) and a sumocfg with a flow across it."""
    from lift_bench.sumo_tools import run_tool

    folder.mkdir(parents=True, exist_ok=True)
    run_tool("netgenerate", ["--grid", "--grid.number", "3", "--grid.length", "200", "--grid.attach-length", "200",
                             "--default-junction-type", "traffic_light", "--no-turnarounds", "true",
                             "--output-file", "net.xml"], cwd=folder)
    (folder / "trips.xml").write_text('<routes>\n    <flow id="f" begin="0" end="300" period="10" from="bottom1B0" '
                                      'to="B2top1"/>\n</routes>\n')
    (folder / "user.sumocfg").write_text('<configuration><input><net-file value="net.xml"/><route-files '
                                         'value="trips.xml"/></input><time><begin value="0"/><end value="300"/>'
                                         '</time></configuration>\n')
    return folder / "user.sumocfg"


def test_calibrate_on_a_users_network_measures_its_movement_types(tmp_path):
    """On a network of its own, calibrate measures each movement type on a test junction of
    the net's geometry: the left turns' internal lanes as the net has them, their permissive
    green's gap acceptance fitted (Harders) and written into the preset with LIFT's and
    lwr's capacities beside micro's, tau_f the straight saturation headway; the preset runs."""
    import csv

    import sumolib

    cfg = _default_grid(tmp_path / "user")
    preset = tmp_path / "p.yaml"
    proc = liftbench("calibrate", str(cfg), "--seeds", "1", "--gap-seconds", "300", "--out", str(preset),
                     "--figures", str(tmp_path / "fig"))
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "fig" / "user"
    rows = {(r["direction"], r["control"]): r for r in csv.DictReader(open(folder / "movements.csv"))}
    assert ("left", "permissive") in rows and ("straight", "signalized") in rows
    net = sumolib.net.readNet(str(cfg.parent / "net.xml"), withInternal=True)
    lefts = [net.getLane(c.getViaLaneID()).getSpeed() for e in net.getEdges() for cs in e.getOutgoing().values()
             for c in cs if c.getDirection() == "l" and c.getViaLaneID()]
    assert float(rows[("left", "permissive")]["internal_speed_m_s"]) == pytest.approx(float(np.median(lefts)), abs=0.01)
    params = load_preset(preset).for_scenario("user")
    left = rows[("left", "permissive")]
    # LIFT's gaps fitted to its lag rule on micro's major streams (a permissive green keeps it;
    # the Harders gate is fitted beside it), lwr's to Harders' formula and its capacity curve
    # on micro's major streams
    assert left["lift_rule"] == "lag" and float(left["gate_critical_gap_s"]) > 0
    assert params.lift.gaps.permissive.rule == "lag"
    assert params.lift.gaps.permissive.critical_gap == pytest.approx(float(left["lag_critical_gap_s"]), abs=0.01)
    assert params.lift.gaps.permissive.follow_up == pytest.approx(float(left["lag_follow_up_s"]), abs=0.01)
    assert params.lwr.gaps.permissive.critical_gap == pytest.approx(float(left["critical_gap_s"]), abs=0.01)
    assert params.lwr.gaps.permissive.follow_up == pytest.approx(float(left["follow_up_s"]), abs=0.01)
    curve = [[float(v) for v in point.split(":")] for point in left["lwr_curve_veh_h"].split()]
    assert [list(p) for p in params.lwr.gaps.permissive.curve] == curve and len(curve) >= 5
    assert all(b[0] > a[0] and b[1] <= a[1] for a, b in zip(curve, curve[1:]))
    assert not params.lift.gaps.permissive.curve
    straight = rows[("straight", "signalized")]
    assert params.lift.tau_f == pytest.approx(float(straight["saturation_headway_s"]), abs=1e-3)
    startup = [float(h) for h in straight["startup_headways_s"].split()]
    assert list(params.lift.startup_headways) == startup and startup and startup[0] > params.lift.tau_f
    assert params.lift.yielding and params.lift.movement_speeds
    # turns queue in their own lanes, with micro's strategic look-ahead (SUMO's defaults here)
    assert params.lift.lane_queues and (params.lift.lane_lookahead, params.lift.lookahead_left) == (10.0, 2.0)
    # the mixed stream: a straight vehicle right behind a turner is slowed, and LIFT keeps the
    # share of that slowness the ones further back keep
    mixed = yaml.safe_load(preset.read_text())["provenance"]["mixed_stream"]
    excess = mixed["excess_s_behind_turner"]
    assert mixed["straight"] == "straight signalized" and mixed["turn"] in ("left signalized", "right signalized")
    assert excess[1] > 0.1 and excess[1] > excess[max(excess)]
    assert params.lift.recovery == mixed["recovery"] and 0.0 < params.lift.recovery < 0.95
    curves = [r for r in csv.DictReader(open(folder / "gap_acceptance.csv")) if r["direction"] == "left"]
    micro = [float(r["micro_veh_h"]) for r in curves]
    assert len(curves) == 7 and micro[0] > 1000 and micro[-1] < 0.3 * micro[0]
    for model in ("lift", "lwr"):
        values = [float(r[f"{model}_veh_h"]) for r in curves]
        assert values[0] == pytest.approx(micro[0], rel=0.2) and values[-1] < 0.5 * values[0], model
    for model in ("lift", "lwr"):  # each one's rule fitted to micro's streams
        values = [float(r[f"{model}_veh_h"]) for r in curves]
        print("micro", micro, model, values)
        assert max(abs(a - b) for a, b in zip(values, micro)) < 0.1 * micro[0], model
    assert (folder / "movements.png").stat().st_size > 0
    run = liftbench("run", str(cfg), "--params", str(preset), "--models", "lift,lwr", "--horizon", "120",
                    "--out", str(tmp_path / "res"), "--no-progress")
    assert run.returncode == 0, run.stderr


@pytest.mark.parametrize("values,says", [({"lcCooperative": 1.5}, "lcCooperative: 1.5 must be in [0, 1]"),
                                         ({"lcCoop": 0.5}, "lcCoop: not a lane-change parameter"),
                                         ({"lcAssertive": "high"}, "must be a number")])
def test_a_presets_lane_change_parameters_are_checked(values, says):
    with pytest.raises(schema.ConfigError, match=re.escape(says)):
        schema.build(MicroParams, {"lane_change": values}, "p.yaml", "micro")


def test_a_two_lane_queue_is_measured_per_lane(tmp_path):
    """A standing queue on two lanes discharges as two one-lane queues: per lane, the same
    saturation headway (within 3 %), start-up headways and stop offset as on one lane. Pooled,
    the two lanes' crossings would give half the headway (a tau_f of 0.77 s on a netgenerate
    network of two-lane roads, before each lane was measured on its own)."""
    from lift_bench.calibration.derive import measure
    from lift_bench.calibration.estimators import startup_headways
    from lift_bench.calibration.junctions import JunctionMovement, Vehicle, saturation

    micro = load_preset("paper").for_scenario("corridor", "corridor").micro
    measured = {}
    for lanes in (1, 2):
        m = JunctionMovement("straight", "signalized", 13.89, lanes, 14.4, 13.89)
        greens = saturation(m, Vehicle(5.0, 2.5), micro, tmp_path / f"lanes{lanes}", 1, 60.0, 40.0, 3, 3.0)
        assert len(greens) == 2 * lanes  # one per onset after the first, per lane
        measured[lanes] = measure(greens)
        startup = startup_headways(greens, measured[lanes].saturation_headway.mean)
        assert startup and startup[0] > measured[lanes].saturation_headway.mean
    one, two = measured[1], measured[2]
    assert two.saturation_headway.mean == pytest.approx(one.saturation_headway.mean, rel=0.03)
    assert two.saturation_headway.mean > 1.3
    assert two.stop_offset.mean == pytest.approx(one.stop_offset.mean, abs=0.3)
    assert two.jam_spacing.mean == pytest.approx(7.5, abs=0.3)
