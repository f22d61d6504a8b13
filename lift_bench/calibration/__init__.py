"""``liftbench calibrate``: measure micro SUMO on small test networks, derive MESO and LIFT
parameters from the measurements, and write them as a preset with their provenance.

A corridor or a lane drop: its approach, its vehicle type, link speed and signal plan
(``experiments``). Any other network (grid, sumo, osm): test junctions of each of its own
movement types (``network``, ``movements``). The test networks never read the scenario's
evaluation results and run with the benchmark's own micro settings.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..config import CorridorLayout, LanedropLayout
from ..presets import MicroParams, ModelParams, load_preset
from ..scenarios import load_scenario
from .. import workers
from ..errors import UserError
from .derive import Measured, derive, measure
from .experiments import Experiment, experiment_for, meso_served_per_green, run_experiment
from .merge import DEMAND_S, HORIZON_S, INSERT_EVERY_S, best_trial, search_merge
from .network import KINDS as NETWORK_KINDS
from .network import NetworkCalibration, calibrate_network
from .network import summary_rows as network_rows
from .preset_file import provenance_header, write_preset


@dataclass(frozen=True)
class Calibration:
    scenario: str
    measured: Measured
    params: ModelParams
    paper: ModelParams
    reasons: dict
    preset_path: Path
    figure: Path
    experiment: Experiment
    merge_trials: list = dataclasses.field(default_factory=list)  # the lane drop's merge search
    merge_figure: Path | None = None


EXPERIMENT_KINDS = ("corridor", "lanedrop")  # the kinds ``experiments`` builds a test network for


def calibrate(scenario: str, sigma: float | None = None, seeds: int = 3, cycles: int | None = None,
              out: Path | None = None, figure_dir: Path = Path("results") / "calibration",
              base_preset: str = "paper", gap_seconds: float | None = None) -> Calibration | NetworkCalibration:
    sc = load_scenario(scenario)
    if seeds < 1:
        raise UserError(f"--seeds {seeds}: must be >= 1")
    if cycles is not None and not 1 <= cycles <= 1000:
        raise UserError(f"--cycles {cycles}: must be in [1, 1000]")
    if sigma is not None and not 0 <= sigma <= 1:
        raise UserError(f"--sigma {sigma:g}: must be in [0, 1]")
    if gap_seconds is not None and not 60 <= gap_seconds <= 36000:
        raise UserError(f"--gap-seconds {gap_seconds:g}: must be in [60, 36000]")
    network = sc.kind in NETWORK_KINDS
    if network and cycles is not None:
        raise UserError(f"--cycles: only for the kinds {', '.join(EXPERIMENT_KINDS)} (a {sc.kind} network is "
                        "measured on test junctions of its own movements)")
    if not network and gap_seconds is not None:
        raise UserError(f"--gap-seconds: only for the kinds {', '.join(NETWORK_KINDS)} (a {sc.kind} has no "
                        "yielding movement)")
    paper = load_preset(base_preset).for_scenario(sc.name, sc.kind)
    micro = dataclasses.replace(paper.micro, sigma=sigma) if sigma is not None else paper.micro
    base = dataclasses.replace(paper, micro=micro)
    seed_list = [sc.seed + k for k in range(seeds)]
    # by default beside the figure, never over the tracked configs/*-calibrated.yaml (every
    # later manifest would say "-dirty"); --out configs/<name>-calibrated.yaml replaces one
    preset_path = Path(out) if out else Path(figure_dir) / f"{sc.name}-calibrated.yaml"
    command = f"liftbench calibrate {scenario}" + (f" --sigma {sigma:g}" if sigma is not None else "")
    if network:
        times = {} if gap_seconds is None else {"measured": float(gap_seconds)}
        return calibrate_network(sc, base, paper, command + (f" --gap-seconds {gap_seconds:g}" if times else ""),
                                 seed_list, preset_path, figure_dir, **times)
    exp = experiment_for(sc, cycles)
    trials, merge_reason = [], None
    if isinstance(sc.layout, LanedropLayout):  # micro's merge first: the headways are measured with its setting
        with tempfile.TemporaryDirectory(prefix="liftbench-calibrate-") as tmp:
            trials = search_merge(sc, micro, seed_list, Path(tmp), workers.run_tasks)
        micro, merge_reason = _merge_choice(trials, micro)
        base = dataclasses.replace(paper, micro=micro)
    with tempfile.TemporaryDirectory(prefix="liftbench-calibrate-") as tmp:
        tasks = {f"micro seed {s}": (run_experiment, (sc, micro, exp, Path(tmp) / f"seed{s}", s)) for s in seed_list}
        results = workers.run_tasks(tasks)
        greens = [g for key in tasks for g in results[key]]
    if not any(g.crossings for g in greens):
        raise UserError("calibration: no vehicle crossed the stop line in the micro test network")
    measured = measure(greens, exp.skip)
    green, yellow = _signal_lengths(sc.layout)
    l_eff = sc.vehicle.effective_length
    meso_served = None
    if green is not None:
        probe = dataclasses.replace(base.meso, **{k: measured.saturation_headway.mean - l_eff / sc.speed
                                                  for k in ("tauff", "taufj", "taujf")})
        with tempfile.TemporaryDirectory(prefix="liftbench-calibrate-") as tmp:
            meso_served = workers.in_fresh_process(meso_served_per_green, sc, probe, exp, Path(tmp), sc.seed)
    params, reasons = derive(measured, base, l_eff, sc.speed, green, yellow, meso_served)
    if merge_reason:
        reasons = {"micro merge": merge_reason, **reasons}
    provenance = {
        **provenance_header(command, sc.source, seed_list, micro),
        "experiment": {"approach_m": exp.approach, "speed_m_s": exp.speed, "cycle_s": exp.cycle,
                       "phases": [[d, s] for d, s in exp.phases], "cycles": exp.cycles,
                       "warmup_cycles": exp.warmup_cycles, "insert_every_s": exp.insert_every,
                       "skip_vehicles": exp.skip},
        "measured": measured.as_dict(),
        **({"merge": {"demand_s": DEMAND_S, "horizon_s": HORIZON_S, "insert_every_s_per_lane": INSERT_EVERY_S,
                      "trials": [trial.as_dict() for trial in trials]}} if trials else {}),
        "choices": reasons,
    }
    write_preset(preset_path, sc.name, params, provenance)
    from ..plots import calibration_fit, merge_search

    figure_dir = Path(figure_dir) / sc.name
    figure_dir.mkdir(parents=True, exist_ok=True)
    figure = calibration_fit(greens, measured, params.lift, green, yellow, f"{sc.name}: micro calibration",
                             figure_dir / "calibration")[0]
    merge_figure = None
    if trials:
        lanes = min(e.lanes for e in sc.layout.edges)
        merge_figure = merge_search(trials, lanes * 3600.0 / params.lift.tau_f,
                                    f"{sc.name}: micro's merge into the bottleneck, saturated, lowest of "
                                    f"{len(seed_list)} seed(s)", figure_dir / "merge")[0]
    return Calibration(sc.name, measured, params, paper, reasons, preset_path, figure, exp, trials, merge_figure)


def _merge_choice(trials: list, micro: MicroParams) -> tuple[MicroParams, str]:
    """Micro with the merge search's best safe setting (``merge.best_trial``), and why."""
    best = best_trial(trials)
    if best is None:
        return micro, "no merge setting ran without a collision or an emergency braking: micro keeps the preset's"
    own = next((t for t in trials if t.action_step == micro.action_step and t.lane_change == micro.lane_change), None)
    before = f" (the preset's setting: {own.discharge:.0f})" if own else ""
    return (dataclasses.replace(micro, action_step=best.action_step, lane_change=best.lane_change),
            f"{best.label}: {best.discharge:.0f} veh/h out of the bottleneck with a saturated merge{before}, the "
            f"highest of {len(trials)} settings without a collision or an emergency braking")


def _signal_lengths(layout) -> tuple[float | None, float]:
    """(green, yellow) of the scenario's plain signal plan; (None, 0) if unsignalized."""
    if not isinstance(layout, CorridorLayout):
        return None, 0.0
    plan = layout.signals.plain
    green = sum(p.duration for p in plan if p.state in ("G", "g"))
    yellow = sum(p.duration for p in plan if p.state == "y")
    return green, yellow


def summary_rows(cal: Calibration | NetworkCalibration) -> list[tuple[str, str, str]]:
    """(quantity, calibrated or measured, paper) rows for the terminal table."""
    if isinstance(cal, NetworkCalibration):
        return network_rows(cal)
    m = cal.measured

    def spread(e, unit=""):
        return f"{e.mean:.3f} ± {e.std:.3f}{unit} (n={e.n})"

    rows = [
        ("measured: saturation headway", spread(m.saturation_headway, " s"), ""),
        ("measured: vehicles per green", spread(m.vehicles_per_green), ""),
        ("measured: first-vehicle lost time", spread(m.first_lost_time, " s"), ""),
        ("measured: start of saturation line", spread(m.saturation_intercept, " s"), ""),
        ("measured: crossings in yellow per green", spread(m.yellow_crossings), f"latest {m.yellow_latest:.2f} s in"),
        ("measured: start-up wave speed w", spread(m.wave_speed, " m/s"), f"pooled {m.wave_speed_pooled:.3f}"),
        ("measured: stop offset of the first", spread(m.stop_offset, " m"), ""),
        ("measured: jam spacing", spread(m.jam_spacing, " m"), ""),
    ]
    for trial in cal.merge_trials:
        rows.append((f"measured: merge, {trial.label}", f"{trial.discharge:.0f} veh/h",
                     "" if trial.safe else f"{trial.collisions} collisions, {trial.emergency_brakings} emergency"))
    if cal.merge_trials:
        for name in ("action_step", "lane_change"):
            rows.append((f"micro {name}", str(getattr(cal.params.micro, name)), str(getattr(cal.paper.micro, name))))
    lift, paper = cal.params.lift, cal.paper.lift
    for name in ("tau_f", "tau_j", "reaction", "yellow_is_green", "stop_offset"):
        rows.append((f"lift {name}", str(getattr(lift, name)), str(getattr(paper, name)) if paper else ""))
    for name in ("tauff", "taufj", "taujf", "taujj"):
        rows.append((f"meso {name}", str(getattr(cal.params.meso, name)), str(getattr(cal.paper.meso, name))))
    return rows
