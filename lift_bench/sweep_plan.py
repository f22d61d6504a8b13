"""A sweep's plan and state on disk (``sweep.json``): what it runs and how far it got, read
through the command line's rules. Apart from ``sweep`` (the only module that knows Dask),
so that the commands reading a finished sweep (``evaluate``) need nothing of its running."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from . import schema, staging, store
from .config import MAX_HORIZON, MAX_SEED, OSM_SUFFIXES, SCENARIO_DIR
from .errors import UserError
from .models import BASE_PERIOD, KNOWN_MODELS
from .schema import all_of, between, each, field, non_empty, non_negative

SWEEP_FILE = "sweep.json"
MAX_SEEDS = 1000
PRESET_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-")
TASK_STATES = ("pending", "done", "failed")


def _distinct(values) -> str | None:
    return None if len(set(values)) == len(values) else "a value is listed twice"


def _preset_name(name: str) -> str | None:
    return None if name and (set(name) <= PRESET_NAME_CHARS or Path(name).suffix in (".yaml", ".yml")) else \
        "must be a preset name or a preset file"


def _horizon(value: float) -> str | None:
    if not 0 < value <= MAX_HORIZON:
        return f"must be in (0, {MAX_HORIZON:g}] s"
    return None if value % BASE_PERIOD == 0 else f"must be a multiple of {BASE_PERIOD:g} s"


@dataclass(frozen=True, kw_only=True)
class _PlanFile:
    scenario: str = field(check=non_empty)
    scenario_sha256: str | None = field(None)
    seeds: list[int] = field(check=all_of(non_empty, lambda v: None if len(v) <= MAX_SEEDS else
                                          f"more than {MAX_SEEDS} seeds", each(between(0, MAX_SEED)), _distinct))
    presets: list[str] = field(check=all_of(non_empty, each(_preset_name), _distinct))
    models: list[str] = field(check=all_of(non_empty, each(lambda m: None if m in KNOWN_MODELS else
                                                           f"{m!r} is not a model"), _distinct))
    horizon: float | None = field(None, check=_horizon)


@dataclass(frozen=True, kw_only=True)
class _TaskState:
    state: str = field(check=lambda v: None if v in TASK_STATES else f"must be one of {', '.join(TASK_STATES)}")
    error: str | None = field(None)
    wall_time_s: float | None = field(None, check=non_negative)
    peak_rss_mib: float | None = field(None, check=non_negative)


@dataclass(frozen=True, kw_only=True)
class _SweepFile:
    plan: _PlanFile = field()
    tasks: dict[str, _TaskState] = field({})


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep runs: the scenario as given (name or file) and the sha256 of its file,
    seeds, presets, models and horizon (None: the scenario's)."""

    scenario: str
    scenario_sha256: str | None  # of the scenario's file when the sweep started
    seeds: tuple[int, ...]
    presets: tuple[str, ...]
    models: tuple[str, ...]
    horizon: float | None

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> "SweepPlan":
        return cls(data["scenario"], data["scenario_sha256"], tuple(data["seeds"]), tuple(data["presets"]),
                   tuple(data["models"]), data["horizon"])


def parse_seeds(text: str) -> tuple[int, ...]:
    """``1-20``, ``1,2,5`` or ``1-5,9``: distinct seeds in the order given."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise UserError(f"--seeds {text}: expected seeds like 1-20 or 1,3,7") from None
        if last < first:
            raise UserError(f"--seeds {text}: range {part.strip()} runs backwards")
        if last - first >= MAX_SEEDS:
            raise UserError(f"--seeds {text}: more than {MAX_SEEDS} seeds")
        seeds += range(first, last + 1)
    if len(set(seeds)) != len(seeds):
        raise UserError(f"--seeds {text}: a seed is listed twice")
    if len(seeds) > MAX_SEEDS:
        raise UserError(f"--seeds {text}: more than {MAX_SEEDS} seeds")
    outside = [seed for seed in seeds if not 0 <= seed <= MAX_SEED]
    if outside:
        raise UserError(f"--seeds {text}: seed {outside[0]} must be in [0, {MAX_SEED}]")
    return tuple(seeds)


def scenario_file(scenario: str) -> Path:
    """The file a scenario argument names (a built-in name: the package's YAML)."""
    if Path(scenario).suffix == ".sumocfg" or scenario.endswith(OSM_SUFFIXES):
        return Path(scenario)
    return schema.find_yaml(scenario, SCENARIO_DIR, "scenario")


def scenario_digest(scenario: str) -> str | None:
    """sha256 of the scenario's file (None if it is gone)."""
    try:
        return store.file_sha256(scenario_file(scenario))
    except (OSError, UserError):
        return None


def plan_for(scenario: str, seeds: tuple[int, ...], presets: tuple[str, ...], models: tuple[str, ...],
             horizon: float | None) -> SweepPlan:
    """A plan; a scenario given as a path is kept as an absolute one, so ``--resume`` works
    from any folder."""
    if Path(scenario).is_file():
        scenario = str(Path(scenario).resolve())
    return SweepPlan(scenario, scenario_digest(scenario), seeds, presets, models, horizon)


def read_plan(folder: Path) -> tuple[SweepPlan, dict]:
    """The plan and task states of a sweep folder, read through the same rules as the
    command line's options (a UserError naming the file and the key if anything is off)."""
    path = Path(folder) / SWEEP_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except FileNotFoundError:
        raise UserError(f"{folder}: not a sweep folder (no {SWEEP_FILE})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not a valid sweep file: {exc}") from None
    checked = schema.build(_SweepFile, data, str(path))
    p = checked.plan
    plan = SweepPlan(p.scenario, p.scenario_sha256, tuple(p.seeds), tuple(p.presets), tuple(p.models), p.horizon)
    return plan, {key: {k: v for k, v in dataclasses.asdict(state).items() if v is not None}
                  for key, state in checked.tasks.items()}


def _no_constant(constant: str):
    raise ValueError(f"{constant} is not JSON")


def write_state(folder: Path, plan: SweepPlan, tasks: dict) -> None:
    staging.write_text(Path(folder) / SWEEP_FILE,
                       json.dumps({"plan": plan.to_json(), "tasks": tasks}, indent=2, sort_keys=True) + "\n")


def check_resumable(plan: SweepPlan) -> None:
    """A resumed sweep must run what it started with: the scenario file unchanged."""
    if scenario_digest(plan.scenario) != plan.scenario_sha256:
        raise UserError(f"{plan.scenario}: changed (or gone) since the sweep started; start a new sweep")
