"""The models, each behind one interface.

``run(built, params, horizon, out, progress, xml=False)`` simulates a built scenario until
``horizon`` seconds and writes, into folder ``out``, ``edgedata.parquet`` (SUMO's edgeData
columns, ``lift_bench.edgedata``; with ``xml`` SUMO's ``edgedata.xml`` too) at BASE_PERIOD and
``tripinfo.xml``, and, where the model has vehicles, ``stays.parquet`` (or ``stays.csv``, which
the run stores as Parquet after the model, ``stays``): per vehicle and edge
when it came onto the edge (crossed the stop line upstream, or departed) and when it left it
(empty if still on it at the horizon); ``progress(t)`` is called with the simulated time as
it advances. A
module may have ``check(built, params)``, run before any model starts, that raises a
UserError for input the model cannot run on (SUMO's models check their own input).
"""

from __future__ import annotations

import importlib
import importlib.util

from ..config import BASE_PERIOD  # noqa: F401  (the models' base period, which their callers import from here)
EDGEDATA = "edgedata.parquet"
EDGEDATA_XML = "edgedata.xml"  # written beside it on request (``run --xml``)
TRIPINFO = "tripinfo.xml"
STAYS = "stays.csv"  # as SUMO's and uxsim's runs write them (LIFT writes the Parquet itself); ``stays.store`` makes them:
STAYS_PARQUET = "stays.parquet"
STAY_COLUMNS = ["vehicle", "edge", "in", "out"]
FLUIDS = ("lwr",)  # models of fluid vehicles: no stays
FCD = "fcd.xml"  # micro's vehicle positions each second, written only when a run records trajectories


def point_note(models: str, verb: str = "counts") -> str:
    """The run's note for models whose edges count a vehicle as a point (``verb`` agrees
    with ``models``)."""
    return (f"{models} {verb} a vehicle on an edge as a point, SUMO's edgeData counts micro's until its rear has "
            f"left it (its length at its speed after each stop line, about 2 % of micro's vehicle-hours on a signal "
            f"grid; lift's rear_on_edge counts it too)")

# model name -> "module:function", imported lazily so that a worker process loads only the
# engine it runs (libsumo is large, and one simulation per process).
_RUNNERS = {
    "micro": "micro:run",
    "micro-twin": "micro_twin:run",
    "meso": "meso:run",
    "meso-ltm": "meso:run_ltm",
    "lift": "lift_model:run",
    "lwr": "lwr_model:run",
    "uxsim": "uxsim_model:run",
}
# peer models: the package an optional extra installs for each
PEERS = {"uxsim": "uxsim"}
PEER_EXTRA = 'pip install -e ".[peers]"'
KNOWN_MODELS = tuple(_RUNNERS)  # every model a run folder may hold
MODELS = tuple(m for m in _RUNNERS if m not in PEERS or importlib.util.find_spec(PEERS[m]) is not None)
# models a run holds only when --models names them: micro-twin measures the reference's own
# spread, a second micro run that most runs need not pay for
OPT_IN = ("micro-twin",)
DEFAULT_MODELS = tuple(m for m in MODELS if m not in OPT_IN)
# the runners that also record vehicle trajectories, where a model writes them as an output
# of its own (LIFT's come from its stays, see ``views.trajectories``)
_TRAJECTORY_RUNNERS = {"micro": "micro:run_with_trajectories"}


def edgedata_file(folder) -> "Path":
    """A model folder's edgeData: its Parquet, or an older run's XML."""
    from pathlib import Path

    parquet, xml = Path(folder) / EDGEDATA, Path(folder) / EDGEDATA_XML
    return xml if xml.is_file() and not parquet.is_file() else parquet


def runner(name: str, trajectories: bool = False):
    module, func = (_TRAJECTORY_RUNNERS.get(name, _RUNNERS[name]) if trajectories else _RUNNERS[name]).split(":")
    return getattr(importlib.import_module(f"{__name__}.{module}"), func)


def check(name: str, built, params) -> None:
    """The model's own input check, if it has one."""
    module = importlib.import_module(f"{__name__}.{_RUNNERS[name].split(':')[0]}")
    if hasattr(module, "check"):
        module.check(built, params)


def describe(models, built, params) -> tuple[list[str], dict]:
    """What the chosen models leave out or approximate on this network: every model's own
    ``describe(built, params)`` (notes, facts), if it has one; the notes once each, the
    facts per model."""
    notes, facts = [], {}
    for name in models:
        module = importlib.import_module(f"{__name__}.{_RUNNERS[name].split(':')[0]}")
        if hasattr(module, "describe"):
            own, facts[name] = module.describe(built, params)
            notes += [n for n in own if n not in notes]
    return notes, facts
