"""``liftbench bench``: wall time and peak memory of each model on one scenario.

Models run one after another, each in a fresh worker process, so a timing is never shared
with another simulation on the same core; with ``repeat`` > 1 they take turns, round by
round, and the fastest of each counts, and peak memory is that model's own process
(interpreter and imports included). Speeds are compared as ratios from the same run.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from .runner import RunRequest, check_models, run_one
from .scenarios import build
from .workers import in_fresh_process


def benchmark(request: RunRequest, repeat: int = 1) -> dict[str, dict]:
    """Per model: best wall time over ``repeat`` runs (s) and peak RSS (MiB)."""
    stats: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="liftbench-bench-") as tmp:
        built = build(request.scenario, Path(tmp) / "scenario")
        check_models(built, request)
        runs: dict[str, list[dict]] = {m: [] for m in request.models}
        for k in range(repeat):  # round by round, so a slow spell of the machine hits every model
            for model in request.models:
                args = (model, built, request.params, request.horizon, Path(tmp) / f"{model}-{k}")
                runs[model].append(in_fresh_process(run_one, *args))
        for model, timings in runs.items():
            stats[model] = {
                "wall_time_s": min(r["wall_time_s"] for r in timings),
                "peak_rss_mib": max(r["peak_rss_mib"] for r in timings),
            }
    return stats


def format_table(stats: dict[str, dict], scenario: str, horizon: float) -> str:
    lines = [f"scenario {scenario}, horizon {horizon:g} s", f"{'model':<10}{'wall s':>10}{'peak MiB':>10}"]
    for model, s in stats.items():
        lines.append(f"{model:<10}{s['wall_time_s']:>10.3f}{s['peak_rss_mib']:>10.1f}")
    if "lift" in stats and "meso-ltm" in stats:
        ratio = stats["lift"]["wall_time_s"] / stats["meso-ltm"]["wall_time_s"]
        lines.append(f"wall time lift / meso-ltm = {ratio:.2f}")
    return "\n".join(lines)
