"""The models, each behind one interface.

``run(built, params, horizon, out, progress)`` simulates a built scenario until ``horizon``
seconds and writes, into folder ``out``, SUMO-schema ``edgedata.xml`` at BASE_PERIOD and
``tripinfo.xml``; ``progress(t)`` is called with the simulated time as it advances.
"""

from __future__ import annotations

import importlib

BASE_PERIOD = 60.0
EDGEDATA = "edgedata.xml"
TRIPINFO = "tripinfo.xml"

# model name -> "module:function", imported lazily so that a worker process loads only the
# engine it runs (libsumo is large, and one simulation per process).
_RUNNERS = {
    "micro": "micro:run",
    "meso": "meso:run",
    "meso-ltm": "meso:run_ltm",
    "lift": "lift_model:run",
    "lwr": "lwr_model:run",
}
MODELS = tuple(_RUNNERS)


def runner(name: str):
    module, func = _RUNNERS[name].split(":")
    return getattr(importlib.import_module(f"{__name__}.{module}"), func)
