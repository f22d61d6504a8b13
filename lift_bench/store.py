"""The results store: ``results/<scenario>/<run-id>/`` plus a ``latest`` symlink per scenario.

A run is written into a hidden ``.<run-id>.partial`` folder and renamed when complete, so a
folder without the dot always holds a finished run (manifest.json and the edge table included).
A run that failed on something other than the user's input keeps its logs in a hidden
``.failed-<run-id>`` folder, named in the error message. Run ids carry the start time to
the millisecond and are reserved by an atomic mkdir, so runs started together never
collide; ``latest`` moves, under a lock, only to a run newer than the one it names.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import traceback
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from . import staging
from .errors import ModelRunError, UserError

try:
    import fcntl
except ImportError:  # not on Windows: concurrent runs there may race for ``latest``
    fcntl = None

MANIFEST = "manifest.json"
DEPARTURES = "scenario/departures.csv"  # the built scenario's, in every run folder
LATEST = "latest"
PARTIAL = ".partial"
FAILED = ".failed-"
ERROR_LOG = "error.log"
# a sweep's folder (``sweep``): <scenario>/sweeps/<sweep-id>/, held by its lock while a
# sweep runs on it; its task scratch folders and Dask's scratch space live inside it
SWEEPS = "sweeps"
SWEEP_LOCK = ".lock"
TASKS = ".tasks"
DASK_SCRATCH = ".dask-scratch"
_RUN_ID = re.compile(r"(\d{8}-\d{6})(?:\.(\d{3}))?-s\d+(?:-(\d+))?")


def timestamp() -> str:
    """UTC now to the millisecond, as run and sweep ids begin: ``20261214-054403.123``."""
    now = datetime.now(timezone.utc)
    return f"{now:%Y%m%d-%H%M%S}.{now.microsecond // 1000:03d}"


def new_run_id(seed: int) -> str:
    return f"{timestamp()}-s{seed}"


def newest(folders):
    """The folder whose name is the latest run id (None if there is none)."""
    return max(folders, key=lambda f: start_key(Path(f).resolve().name) or ("",), default=None)


def point_latest(folder: Path) -> str | None:
    """Point ``latest`` beside ``folder`` at it, in one atomic replace; unless ``latest`` is
    something liftbench did not write there (a folder, a file, a link to elsewhere): then it
    is left alone, and the returned line says why (None when it was pointed)."""
    link = folder.parent / LATEST
    if link.is_symlink():
        if not _is_ours(os.readlink(link)):
            return f"{link} links to {os.readlink(link)}, not to a run beside it: left alone (the run is {folder})"
    elif link.exists():
        kind = "a folder" if link.is_dir() else "a file"
        return f"{link} is {kind}, not the link liftbench writes: left alone (the run is {folder})"
    tmp = folder.parent / f".{LATEST}.{os.getpid()}.tmp"
    try:
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(folder.name)
        os.replace(tmp, link)
    finally:
        if tmp.is_symlink():
            tmp.unlink()
    return None


def _is_ours(target: str) -> bool:
    """A ``latest`` link liftbench wrote: to a sibling by name (a run or sweep id)."""
    return "/" not in target and target not in ("", ".", "..") and not target.startswith(".")


def start_key(name: str):
    """Sort key of a run id by start time (None for a folder not named like one)."""
    m = _RUN_ID.fullmatch(name)
    return None if m is None else (m[1], m[2] or "000", int(m[3] or 0))


@dataclass
class StagedRun:
    staging: Path
    final: Path
    warning: str | None = None  # why ``latest`` was left alone, once published


def confined(root: Path, *parts: str) -> Path:
    """``root/parts``, refused if it would resolve outside ``root`` (a name with ``..``, a
    symlink pointing elsewhere)."""
    root = Path(root)
    path = root.joinpath(*parts)
    if not path.resolve().is_relative_to(root.resolve()):
        raise UserError(f"{'/'.join(parts)}: would be written outside {root}")
    return path


@contextmanager
def staged_run(root: Path, scenario: str, run_id: str):
    """Yield a StagedRun; on success its staging folder becomes ``final`` (and ``latest``
    if it is the newest; ``StagedRun.warning`` says why not where ``latest`` is not
    liftbench's). On the user's error or an interrupt nothing is kept; on any other failure
    the folder becomes ``.failed-<run-id>`` with ``error.log``, and the error (a
    ModelRunError) names it."""
    parent = confined(root, scenario)
    parent.mkdir(parents=True, exist_ok=True)
    for scenario_folder in staging.folders(Path(root), "*"):  # killed runs' leftovers, of any scenario
        staging.remove_stale(scenario_folder, f".*{PARTIAL}")
    folder, final = _reserve(parent, run_id)
    run = StagedRun(folder, final)
    try:
        yield run
    except (UserError, KeyboardInterrupt, SystemExit):
        shutil.rmtree(folder, ignore_errors=True)
        raise
    except BaseException as exc:
        kept = keep_failed(folder, parent, final.name)
        raise ModelRunError(f"{describe(exc)} ({f'logs kept in {kept}' if kept else 'its folder was removed'})") from None
    staging.release(folder)
    run.warning = _publish(folder, final)


def describe(exc: BaseException) -> str:
    return str(exc) if isinstance(exc, ModelRunError) else f"internal error: {type(exc).__name__}: {exc}"


def _reserve(parent: Path, run_id: str) -> tuple[Path, Path]:
    for suffix in range(10_000):
        name = run_id if suffix == 0 else f"{run_id}-{suffix}"
        if (parent / name).exists():
            continue
        try:
            return staging.make(parent, f".{name}{PARTIAL}"), parent / name
        except FileExistsError:
            continue
    raise ModelRunError(f"{parent}: no free run id for {run_id}")


def keep_failed(folder: Path, parent: Path, name: str) -> Path | None:
    """Keep a failed run's staging ``folder`` as ``parent/.failed-<name>`` (replacing an older
    one liftbench kept) with the traceback in ``error.log``, marked as liftbench's (so that
    ``clean`` may remove it); None if the folder went away."""
    failed = parent / f"{FAILED}{name}"
    if staging.is_marked(failed) and not failed.is_symlink():
        shutil.rmtree(failed, ignore_errors=True)
    try:
        (folder / ERROR_LOG).write_text(traceback.format_exc())
        staging.release(folder)
        staging.mark(folder, "the logs of a failed run")
        folder.rename(failed)
    except OSError:  # the folder went away under the run, or the name is taken
        return None
    return failed


@contextmanager
def _locked(parent: Path):
    if fcntl is None:
        yield
        return
    with open(parent / ".lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _publish(folder: Path, final: Path) -> str | None:
    """Rename the run into place and move ``latest`` to it if it is the newest; the line of
    ``point_latest`` if ``latest`` is not liftbench's."""
    parent = final.parent
    with _locked(parent):
        folder.rename(final)
        link = parent / LATEST
        current = os.readlink(link) if link.is_symlink() else None
        if current and _is_ours(current) and (parent / current / MANIFEST).is_file():
            mine, theirs = start_key(final.name), start_key(current)
            if mine is not None and theirs is not None and theirs > mine:
                return None  # a newer run finished first: latest stays with it
        return point_latest(final)


@dataclass
class Cleaning:
    removed: list[Path]  # (or, with dry_run, that would be)
    kept: list[Path]  # staging folders of runs still going


def clean(root: Path, dry_run: bool = False) -> Cleaning:
    """Remove, under ``root``, what liftbench made and can prove it made, and nothing else:
    in each scenario folder (a real folder directly under ``root``; a link is never
    followed), the staging folders of killed runs (``.<run-id>.partial`` with liftbench's
    owner record, its process gone), the folders of failed runs (``.failed-<run-id>`` with
    liftbench's mark), stale staging folders of killed writers beside and inside run
    folders (``.*.building``), and a sweep's leftovers its next run would remove
    (``sweep.leftovers``). Every path is confined to ``root``."""
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"--out {root}: no such folder")
    top = root.resolve()
    removed, kept = [], []
    for scenario in staging.folders(root, "*"):
        for folder in staging.folders(scenario, f".*{PARTIAL}"):
            if staging.is_ours(folder):
                (removed if staging.is_stale(folder) else kept).append(folder)
        removed += [f for f in staging.folders(scenario, f"{FAILED}*") if staging.is_marked(f)]
        for parent in (scenario, *(f for f in staging.folders(scenario, "*") if _RUN_ID.fullmatch(f.name))):
            removed += staging.remove_stale(parent, ".*.building", dry_run=True)
        for sweep in staging.folders(scenario / SWEEPS, "*"):
            removed += sweep_leftovers(sweep)
    removed = [p for p in sorted(set(removed)) if p.resolve().is_relative_to(top) and p.resolve() != top
               and not _through_link(root, p)]
    if not dry_run:
        for path in removed:
            shutil.rmtree(path, ignore_errors=True)
        removed = [p for p in removed if not p.exists()]
    return Cleaning(removed, sorted(kept))


def _through_link(root: Path, path: Path) -> bool:
    """Whether ``path`` (under ``root``) reaches its folder through a link below ``root``
    (a scenario's ``sweeps`` that links back into ``--out``, say): ``clean`` follows none."""
    parts = path.relative_to(root).parts
    return any((root.joinpath(*parts[:k])).is_symlink() for k in range(1, len(parts) + 1))


def sweep_leftovers(sweep: Path) -> list[Path]:
    """What a killed sweep left in its folder: the scratch folders of its task processes
    (``TASKS``, with their owner gone) and, unless a sweep holds the folder now, Dask's
    scratch space."""
    found = staging.remove_stale(sweep / TASKS, "*", dry_run=True)
    scratch = sweep / DASK_SCRATCH
    if scratch.is_dir() and not scratch.is_symlink() and staging.is_marked(scratch) and staging.free(sweep / SWEEP_LOCK):
        found.append(scratch)
    return found


def write_manifest(folder: Path, manifest: dict) -> None:
    """Strict JSON: a NaN or infinity is a bug upstream, never written as ``Infinity``."""
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True, allow_nan=False) + "\n")


# manifest keys the analysis reads, and what each must be
_MANIFEST_KEYS = {
    "scenario": str, "models": list, "horizon_s": (int, float), "base_period_s": (int, float),
}
_OPTIONAL_KEYS = {"observed_edges": list, "reference": str, "kind": str, "notes": list, "run_id": str,
                  "failed_models": dict, "gridlock": dict}


def _not_json(constant: str):
    raise ValueError(f"{constant} is not JSON")


def read_manifest(run_dir: Path) -> dict:
    """The run's manifest, checked: strict JSON, the keys the analysis reads, their types."""
    path = Path(run_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"), parse_constant=_not_json)
    except (ValueError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not a valid manifest: {exc}") from None
    if not isinstance(manifest, dict):
        raise UserError(f"{path}: not a valid manifest: not a JSON object")
    for key, kind in {**_MANIFEST_KEYS, **_OPTIONAL_KEYS}.items():
        if key not in manifest:
            if key in _MANIFEST_KEYS:
                raise UserError(f"{path}: {key}: missing")
            continue
        value = manifest[key]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise UserError(f"{path}: {key}: {value!r} has the wrong type")
    models = manifest["models"]
    if not models or not all(isinstance(m, str) for m in models) or len(set(models)) != len(models):
        raise UserError(f"{path}: models: must be a non-empty list of distinct model names")
    failed = manifest.get("failed_models", {})
    if not all(isinstance(m, str) and m not in models and isinstance(v, dict) and isinstance(v.get("error"), str)
               for m, v in failed.items()):
        raise UserError(f"{path}: failed_models: must map models not in models to their error")
    gridlock = manifest.get("gridlock", {})
    if not all(m in models and isinstance(v, dict) and isinstance(v.get("since_s"), (int, float))
               and not isinstance(v.get("since_s"), bool) and math.isfinite(v["since_s"]) for m, v in gridlock.items()):
        raise UserError(f"{path}: gridlock: must map models of the run to where and since when they deadlocked")
    if not all(isinstance(e, str) for e in manifest.get("observed_edges", [])):
        raise UserError(f"{path}: observed_edges: must be a list of edge ids")
    for key in ("horizon_s", "base_period_s"):
        if not (math.isfinite(manifest[key]) and manifest[key] > 0):
            raise UserError(f"{path}: {key}: {manifest[key]!r} must be a positive number")
    return manifest


def checksums(folder: Path, names: list[str]) -> dict[str, str]:
    """sha256 of each named file of a run folder, for the manifest."""
    return {name: file_sha256(folder / name) for name in names}


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def verify(folder: Path, manifest: dict, name: str) -> None:
    """Refuse a result file whose content is not what the run wrote (runs that recorded
    checksums; the readers' own checks still apply to older ones)."""
    expected = (manifest.get("checksums") or {}).get(name)
    if expected is None:
        return
    try:
        actual = file_sha256(Path(folder) / name)
    except OSError as exc:
        raise UserError(f"{Path(folder) / name}: cannot read: {exc.strerror}") from None
    if actual != expected:
        raise UserError(f"{Path(folder) / name}: changed or damaged since the run wrote it "
                        f"(its sha256 differs from the one in {MANIFEST})")


def resolve_run(target: str | None, root: Path) -> Path:
    """A run folder from a run folder path, a scenario name (its latest run), or, with no
    target, the newest latest run of any scenario under ``root``."""
    if target is None:
        runs = [link.resolve() for link in Path(root).glob(f"*/{LATEST}") if (link / MANIFEST).is_file()]
        if not runs:
            raise UserError(f"no completed run under {root} (run: liftbench run corridor)")
        return newest(runs)
    path = Path(target)
    if (path / MANIFEST).is_file():
        return path
    latest = Path(root) / target / LATEST
    if (latest / MANIFEST).is_file():
        return latest.resolve()
    check_run_path(target)
    raise UserError(f"no completed run for scenario {target!r} under {root} (run: liftbench run {target})")


def check_run_path(target: str) -> None:
    """Refuse a target that names a folder (an existing one, or a path: a scenario's name
    has no '/') but not a completed run."""
    path = Path(target)
    if path.exists():
        raise UserError(f"{target}: not a completed run folder (no {MANIFEST})")
    if "/" in target or os.sep in target:
        raise UserError(f"{target}: no such run folder")
