"""SUMO's classic mesoscopic model (Eissfeldt's segment headways), and meso-LTM beside it.

The paper sets ``edgelength`` longer than any edge so edges are not split into segments.
meso-LTM (SUMO >= 1.28, ``--meso-ltm``) runs with the same options plus that switch.
"""

from __future__ import annotations

from pathlib import Path

from ..presets import MesoParams, ModelParams
from ..scenarios import BuiltScenario
from .sumo_run import Progress, run_sumo


def meso_options(p: MesoParams) -> list[str]:
    def flag(value: bool) -> str:
        return "true" if value else "false"

    return [
        "--mesosim", "true",
        "--meso-edgelength", f"{p.edgelength:g}",
        "--meso-tauff", f"{p.tauff:g}",
        "--meso-taufj", f"{p.taufj:g}",
        "--meso-taujf", f"{p.taujf:g}",
        "--meso-taujj", f"{p.taujj:g}",
        "--meso-jam-threshold", f"{p.jam_threshold:g}",
        "--meso-junction-control", flag(p.junction_control),
        "--meso-tls-penalty", f"{p.tls_penalty:g}",
        "--meso-multi-queue", flag(p.multi_queue),
        "--meso-lane-queue", flag(p.lane_queue),
    ]


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress: Progress) -> None:
    run_sumo(built, out, horizon, params.meso.step, meso_options(params.meso), progress)


def run_ltm(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress: Progress) -> None:
    options = [*meso_options(params.meso), "--meso-ltm", "true"]
    run_sumo(built, out, horizon, params.meso.step, options, progress)
