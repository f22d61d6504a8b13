"""The results store: ``results/<scenario>/<run-id>/`` plus a ``latest`` symlink per scenario.

A run is written into a hidden ``.<run-id>.partial`` folder and renamed when complete, so a
folder without the dot always holds a finished run (manifest.json and edges.csv included).
"""

from __future__ import annotations

import json
import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from .errors import UserError

MANIFEST = "manifest.json"
TABLE = "edges.csv"
LATEST = "latest"


def new_run_id(seed: int) -> str:
    return datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S") + f"-s{seed}"


@dataclass
class StagedRun:
    staging: Path
    final: Path


@contextmanager
def staged_run(root: Path, scenario: str, run_id: str):
    """Yield a StagedRun; on success its staging folder becomes ``final`` and ``latest``."""
    parent = Path(root) / scenario
    parent.mkdir(parents=True, exist_ok=True)
    final = parent / run_id
    suffix = 1
    while final.exists():
        final = parent / f"{run_id}-{suffix}"
        suffix += 1
    staging = parent / f".{final.name}.partial"
    staging.mkdir()
    try:
        yield StagedRun(staging, final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    staging.rename(final)
    link = parent / f".{LATEST}.tmp"
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(final.name)
    os.replace(link, parent / LATEST)


def write_manifest(folder: Path, manifest: dict) -> None:
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def read_manifest(run_dir: Path) -> dict:
    return json.loads((run_dir / MANIFEST).read_text())


def resolve_run(target: str | None, default_scenario: str, root: Path) -> Path:
    """A run folder from a scenario name (its latest run), a run folder path, or the default."""
    target = target or default_scenario
    path = Path(target)
    if (path / MANIFEST).is_file():
        return path
    latest = Path(root) / target / LATEST
    if (latest / MANIFEST).is_file():
        return latest.resolve()
    if path.exists():
        raise UserError(f"{target}: not a completed run folder (no {MANIFEST})")
    raise UserError(f"no completed run for scenario {target!r} under {root} (run: liftbench run {target})")
