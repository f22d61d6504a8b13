"""``liftbench calibrate`` on a whole network (kinds grid, sumo, osm): the movement table
measured in micro on test junctions of the network's own movement types (``movements``),
the preset derived from it, LIFT's and lwr's capacities on the same junctions, and the
table, the curves and the figure written beside the preset."""

from __future__ import annotations

import csv
import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .. import workers
from ..config import Scenario
from ..errors import UserError
from ..presets import ModelParams
from ..scenarios import build
from .junctions import Vehicle
from .model_runs import choose_lift_rules, model_capacities
from .movements import FLOWS, Table, measure_table, movement_types, network_signal
from .network_preset import derive_network
from .preset_file import provenance_header, write_preset

KINDS = ("grid", "sumo", "osm")
TABLE = "movements.csv"
CURVES = "gap_acceptance.csv"


@dataclass(frozen=True)
class NetworkCalibration:
    scenario: str
    table: Table
    params: ModelParams
    paper: ModelParams
    reasons: dict
    preset_path: Path
    figure: Path
    files: tuple[Path, ...]


def calibrate_network(sc: Scenario, base: ModelParams, paper: ModelParams, command: str, seeds: list[int],
                      preset_path: Path, figure_dir: Path, warmup: float = 300.0, measured: float = 1800.0,
                      flows=FLOWS) -> NetworkCalibration:
    with tempfile.TemporaryDirectory(prefix="liftbench-calibrate-") as tmp:
        built = build(sc, Path(tmp) / "scenario")
        types = movement_types(built.net)
        if not types:
            raise UserError(f"calibrate: {sc.source}: the network has no movement between two road edges")
        mix = built.vehicle_mix
        vehicle = Vehicle(round(mix.length, 3), round(mix.effective_length - mix.length, 3), round(mix.accel, 3),
                          round(mix.decel, 3))
        tests = Path(tmp) / "tests"
        table = measure_table(types, vehicle, base.micro, tests, seeds, flows, warmup, measured, workers.run_tasks,
                              network_signal(built.net), base.lift.major_window, base.lwr.major_window)
        params, _ = derive_network(table, base, vehicle)
        choose_lift_rules(table, params.lift, tests, seeds, warmup, measured)
        params, reasons = derive_network(table, base, vehicle)  # with the rules LIFT's own runs chose
        model_capacities(table, params, tests, seeds, warmup, measured)
    provenance = {
        **provenance_header(command, sc.source, seeds, base.micro),
        "vehicle": dataclasses.asdict(vehicle),
        "gap_acceptance": {"major_flows_veh_h": list(flows), "warmup_s": warmup, "measured_s": measured},
        "movements": [row.record() for row in table.rows],
        "mixed_stream": _mixed_record(table),
        "choices": reasons,
    }
    from ..views.movements import movement_table

    write_preset(preset_path, sc.name, params, provenance)
    folder = Path(figure_dir) / sc.name
    folder.mkdir(parents=True, exist_ok=True)
    files = (_write_table(table, folder / TABLE), _write_curves(table, folder / CURVES))
    figure = movement_table(table, params.lift, vehicle.effective_length, f"{sc.name}: micro movement table",
                            folder / "movements")[0]
    return NetworkCalibration(sc.name, table, params, paper, reasons, preset_path, figure, files)


def _mixed_record(table: Table) -> dict | None:
    """The mixed-stream test LIFT's ``recovery`` comes from (None: the network had no pair)."""
    if table.mixed is None:
        return None
    straight, turn = table.mixed
    return {"straight": f"{straight.direction} {straight.control}", "turn": f"{turn.direction} {turn.control}",
            "every": table.mixed_every,
            "excess_s_behind_turner": {int(k): round(e, 3) for k, e in table.behind_turner.items()},
            "recovery": round(table.recovery, 2)}


def _write_table(table: Table, path: Path) -> Path:
    records = [row.record() for row in table.rows]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)
    return path


def _write_curves(table: Table, path: Path) -> Path:
    """Per yielding type and major flow: micro's capacity, the fitted Harders curve, lift's
    and lwr's (veh/h)."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["direction", "control", "major_veh_h", "micro_veh_h", "harders_veh_h", "lift_veh_h",
                         "lwr_veh_h"])
        for row in table.rows:
            for q, micro in row.capacities.items():
                fit = float(row.fitted([q])[0])
                writer.writerow([row.type.direction, row.type.control, f"{q:g}", f"{micro:.1f}", f"{fit:.1f}",
                                 *(f"{row.models[m][q]:.1f}" if q in row.models.get(m, {}) else "" for m in
                                   ("lift", "lwr"))])
    return path


def summary_rows(cal: NetworkCalibration) -> list[tuple[str, str, str]]:
    """(quantity, calibrated or measured, paper) rows for the terminal table."""
    rows = []
    for row in cal.table.rows:
        t = row.type
        name = f"{t.direction} {t.control} ({t.count}, {t.internal_speed:g} m/s)"
        parts = []
        if row.saturation_headway == row.saturation_headway:
            parts.append(f"headway {row.saturation_headway:.2f} s (FD {row.fd_headway:.2f})")
        parts.append(f"delay {row.free_delay:.2f} s (rule {row.kinematic_delay:.2f})")
        if row.critical_gap == row.critical_gap:
            parts.append(f"approach +{row.approach_delay:.2f} s, gap {row.critical_gap:.1f}/{row.follow_up:.1f} s "
                         f"(lift: {row.lift_rule_text()})")
        if row.startup_headways:
            parts.append("start-up " + " ".join(f"{h:g}" for h in row.startup_headways) + " s")
        rows.append((name, ", ".join(parts), ""))
    if cal.table.mixed is not None:
        straight, turn = cal.table.mixed
        excess = ", ".join(f"{k} behind {e:.2f} s" for k, e in cal.table.behind_turner.items())
        rows.append((f"mixed stream ({straight.direction}, every {cal.table.mixed_every}th {turn.direction})",
                     f"excess over a straight stream's headway, {excess}", ""))
    lift, paper = cal.params.lift, cal.paper.lift
    for name in ("tau_f", "tau_j", "reaction", "stop_offset", "startup_headways", "yellow_used", "yellow_kinematic",
                 "queue_starts", "rear_on_edge", "recovery", "lane_queues"):
        rows.append((f"lift {name}", str(getattr(lift, name)), str(getattr(paper, name))))
    for direction in lift.gaps.table():
        g, p = getattr(lift.gaps, direction), getattr(paper.gaps, direction)
        rows.append((f"lift gaps.{direction}", _gap_text(g), _gap_text(p)))
    lwr, paper_lwr = cal.params.lwr.gaps or lift.gaps, cal.paper.lwr.gaps or paper.gaps
    for direction in lwr.table():
        g, p = getattr(lwr, direction), getattr(paper_lwr, direction)
        rows.append((f"lwr gaps.{direction}", _lwr_gap_text(g), _lwr_gap_text(p)))
    for name in ("tauff", "taufj", "taujf", "taujj"):
        rows.append((f"meso {name}", str(getattr(cal.params.meso, name)), str(getattr(cal.paper.meso, name))))
    return rows


def _gap_text(g) -> str:
    return f"{g.critical_gap} / {g.follow_up} / {g.approach_delay} {g.rule}" + (f" lag >= {g.min_lag}" if g.min_lag else "")


def _lwr_gap_text(g) -> str:
    return f"{g.critical_gap} / {g.follow_up}" + (f", curve of {len(g.curve)} points" if g.curve else "")
