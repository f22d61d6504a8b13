"""Bad configuration gives one clear line naming the file and key, and exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from lift_bench.config import SCENARIO_DIR
from lift_bench.scenarios import load_scenario
from lift_bench.presets import load_preset
from lift_bench.schema import ConfigError

from .conftest import liftbench, liftbench_here, mutate


def corridor_dict() -> dict:
    return yaml.safe_load((SCENARIO_DIR / "corridor.yaml").read_text())


def write(tmp_path: Path, data, name="bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def drop(key: str):
    def apply(d):
        del d[key]
        return d

    return apply


def zero_demand(d):
    for route in d["demand"]["routes"].values():
        route["rates"] = [0 for _ in route["rates"]]
    return d


BAD_SCENARIOS = [
    ("unknown key", mutate("colour", "red"), "colour: unknown key"),
    ("wrong type", mutate("horizon", "three hours"), "horizon: must be a number"),
    ("bool for int", mutate("seed", True), "seed: must be an integer"),
    ("negative length", mutate("layout.link_length", -110), "layout.link_length: must be in [1, 100000] m"),
    ("empty demand", zero_demand, "demand.routes: every rate is zero"),
    ("negative rate", mutate("demand.routes.main.rates.3", -5), "demand.routes.main.rates[3]: must be >= 0"),
    ("no routes", mutate("demand.routes", {}), "demand.routes: must not be empty"),
    ("cycle mismatch", mutate("layout.signals.plain.2.duration", 30), "layout.signals.plain: phases add up to 55 s"),
    ("state width", mutate("layout.signals.merge.0.state", "G"), "layout.signals.merge[0].state"),
    ("bad signal char", mutate("layout.signals.plain.0.state", "X"), "state: unknown signal state 'X'"),
    ("unknown kind", mutate("kind", "roundabout"), "kind: must be one of corridor, lanedrop"),
    ("missing demand", drop("demand"), "demand: is required"),
    ("minor junction", mutate("layout.minor_junction", 9), "layout.minor_junction: J9 does not exist"),
    ("vehicle key", mutate("vehicle.colour", 1), "vehicle.colour: unknown key"),
    ("reference", mutate("reference", "meso"), "reference: must be one of micro, lwr"),
    ("route-end switch", mutate("signals_at_route_ends", "yes"), "signals_at_route_ends: must be true or false"),
]


@pytest.mark.parametrize("label,change,message", BAD_SCENARIOS, ids=[b[0] for b in BAD_SCENARIOS])
def test_bad_scenario_names_file_and_key(tmp_path, label, change, message):
    path = write(tmp_path, change(corridor_dict()))
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    text = str(err.value)
    assert text.startswith("bad.yaml: "), text
    assert message in text
    assert "\n" not in text


def test_invalid_yaml_names_line(tmp_path):
    path = write(tmp_path, "name: corridor\nkind: [unclosed\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: not valid YAML \(line \d+\)"):
        load_scenario(path)


@pytest.mark.parametrize(
    "text,message",
    [
        ("corridor: {micro: {sigma: 2}}", "corridor.micro.sigma: must be in [0, 1]"),
        ("corridor: {meso: {tauff: -1}}", "corridor.meso.tauff: must be > 0"),
        ("corridor: {lift: {tau_f: 1.6}}", "corridor.lift.tau_j: is required"),
        ("corridor: {lift: {tau_f: 1.6, tau_j: 1, startup_headways: [3, -2]}}",
         "corridor.lift.startup_headways[1]: must be > 0"),
        ("corridor: {lwr: {max_step: 0}}", "corridor.lwr.max_step: must be in [0.01, 10] s"),
        ("corridor: {meso: {junction_control: 1}}", "corridor.meso.junction_control: must be true or false"),
        ("[1, 2]", "must map scenario names"),
        ("corridor: {micro: {}, lift: {tau_f: 1.6, tau_j: 1}}", "corridor.meso: is required"),
        ("corridor: {micro: {}, meso: {}}", "corridor.lift: is required"),
        ("corridor: {lift: {tau_f: .inf, tau_j: 1}}", "corridor.lift.tau_f: must be a finite number"),
        ("corridor: {lift: {tau_f: 1.6, tau_j: 1}, lift: {tau_f: 2, tau_j: 1}}", "duplicate key 'lift'"),
        ("corridor: {micro: {step: 0.25, action_step: 0.6}}", "corridor.micro.action_step: 0.6 s must be a multiple"),
        ("corridor: {lift: {tau_f: 1.6, tau_j: 1, gaps: {right: {critical_gap: 9, follow_up: 2.5, min_lag: 3}}}}",
         "corridor.lift.gaps.right.min_lag: only with rule harders"),
        ("corridor: {lift: {tau_f: 1.6, tau_j: 1}, lwr: {gaps: {right: {critical_gap: 9, follow_up: 2.5, "
         "curve: [[0, 1400], [900, 500], [600, 100]]}}}}",
         "corridor.lwr.gaps.right.curve: major flows must rise from 0 or more, got 0, 900, 600"),
        ("corridor: {lift: {tau_f: 1.6, tau_j: 1}, lwr: {gaps: {right: {critical_gap: 9, follow_up: 2.5, "
         "curve: [[0, 1400], [900, 1500]]}}}}",
         "corridor.lwr.gaps.right.curve: capacities must be >= 0 and never rise with the major flow"),
        ("corridor: {lift: {tau_f: 1.6, tau_j: 1}, lwr: {gaps: {right: {critical_gap: 9, follow_up: 2.5, "
         "curve: [[0, 1400, 3]]}}}}",
         "corridor.lwr.gaps.right.curve: each point is [major flow veh/h, capacity veh/h per lane]"),
    ],
)
def test_bad_preset(tmp_path, text, message):
    path = write(tmp_path, text, "preset.yaml")
    with pytest.raises(ConfigError) as err:
        load_preset(path)
    assert message in str(err.value)


def test_preset_without_scenario_section(tmp_path):
    preset = load_preset(write(tmp_path, "lanedrop: {micro: {}, meso: {}, lift: {tau_f: 1.2, tau_j: 1}}", "preset.yaml"))
    with pytest.raises(ConfigError, match="no parameters for scenario 'corridor'"):
        preset.for_scenario("corridor")


def test_builtin_configs_load():
    assert load_scenario("corridor").layout.links == 6
    assert load_scenario("lanedrop").layout.edges[3].lanes == 1
    paper = load_preset("paper")
    assert paper.for_scenario("corridor").lift.tau_f == 1.67
    assert paper.for_scenario("lanedrop").meso.tauff == 1.07
    assert paper.for_scenario("lanedrop").meso.junction_control is False


@pytest.mark.parametrize(
    "args,message",
    [
        (["run", "BAD"], "bad.yaml: layout.link_length: must be in [1, 100000] m"),
        (["run", "nosuchscenario"], "unknown scenario 'nosuchscenario'"),
        (["run", "corridor", "--horizon", "90"], "--horizon 90: must be a positive multiple of 60"),
        (["run", "corridor", "--models", "micro,warp"], "--models: unknown model 'warp'"),
        (["run", "corridor", "--params", "nosuchpreset"], "unknown parameter preset 'nosuchpreset'"),
        (["run", "corridor", "--sigma", "1.5"], "--sigma 1.5: must be in [0, 1]"),
        (["build", "BAD"], "bad.yaml: layout.link_length: must be in [1, 100000] m"),
        (["build", "corridor", "--seed", "-3"], "--seed -3: must be in [0, 2147483647]"),
        (["run", "corridor", "--seed", "-3"], "--seed -3: must be in [0, 2147483647]"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, args, message, capsys):
    bad = write(tmp_path, mutate("layout.link_length", -1)(corridor_dict()))
    args = [str(bad) if a == "BAD" else a for a in args]
    proc = liftbench_here(capsys, *args, "--out", str(tmp_path / "out"))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().count("\n") == 0, proc.stderr
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out" / "corridor").exists() or not any((tmp_path / "out" / "corridor").iterdir())


def test_unwritable_results_folder_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    proc = liftbench("run", "corridor", "--horizon", "60", "--out", str(blocker / "results"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1


def test_route_with_unknown_edge_is_a_user_error(tmp_path):
    data = mutate("demand.routes.main.edges", ["L1", "L9"])(corridor_dict())
    proc = liftbench("build", str(write(tmp_path, data)), "--out", str(tmp_path / "b"))
    assert proc.returncode == 2
    assert "demand.routes.main.edges: edge 'L9' is not in the network" in proc.stderr
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("cmd", [[], ["build"], ["run"], ["bench"], ["compare"], ["fd"], ["report"], ["calibrate"]])
def test_help_explains_itself(cmd):
    proc = liftbench(*cmd, "--help")
    assert proc.returncode == 0
    assert "Usage" in proc.stdout
    assert len(proc.stdout.splitlines()) > 5
