"""SUMO's microscopic simulation (Krauss) with the paper's settings.

Step 0.25 s, action step 1 s with the ballistic update set explicitly. Driver imperfection
``sigma`` and the Krauss ``tau`` come from the preset and are set on the vType through
libsumo, so the scenario's route file stays model-neutral. ``micro_options`` and
``micro_setup`` are shared with the calibration experiments, which must drive exactly the
vehicles the benchmark drives.
"""

from __future__ import annotations

from pathlib import Path

from ..config import MicroParams, ModelParams
from ..scenarios import BuiltScenario
from .sumo_run import Progress, run_sumo

VTYPE = "car"


def micro_options(p: MicroParams) -> list[str]:
    return [
        "--step-method.ballistic", "true",
        "--default.action-step-length", f"{p.action_step:g}",
        "--default.carfollowmodel", "Krauss",
    ]


def micro_setup(p: MicroParams):
    def setup(libsumo) -> None:
        libsumo.vehicletype.setImperfection(VTYPE, p.sigma)
        libsumo.vehicletype.setTau(VTYPE, p.tau)
        libsumo.vehicletype.setActionStepLength(VTYPE, p.action_step, True)

    return setup


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress: Progress) -> None:
    p = params.micro
    run_sumo(built, out, horizon, p.step, micro_options(p), progress, micro_setup(p))
