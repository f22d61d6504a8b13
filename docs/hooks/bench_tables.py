"""MkDocs hook: the performance tables, rendered at build time from ``liftbench bench`` CSVs.

A page line ``<!-- bench: docs/data/bench/NAME.csv -->``, alone on its line (the path from
the repository's top), becomes a Markdown table of that file: a ``bench.csv`` (model, scenario, size, vehicles,
vehicle_link_events, wall_s, peak_mib) gives one row per model, with lift's wall time over
meso-ltm's where both ran at that size; a ``ratios.csv`` (size, vehicle_link_events,
lift_over_meso_ltm) one row per size. A missing file or an unknown header fails the build.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

from mkdocs.exceptions import PluginError

MARKER = re.compile(r"^<!-- bench: (\S+) -->$", re.MULTILINE)
BENCH = ["model", "scenario", "size", "vehicles", "vehicle_link_events", "wall_s", "peak_mib"]
RATIOS = ["size", "vehicle_link_events", "lift_over_meso_ltm"]


def _int(value: str) -> str:
    return f"{int(float(value)):,}".replace(",", " ") if value else "–"


def _num(value: str, digits: int) -> str:
    """Two decimals below 10, one below 1000, none above: 0.18, 15.3, 1095."""
    if not value:
        return "–"
    x = float(value)
    return f"{x:.{digits if x < 10 else 1 if x < 1000 else 0}f}"


def _ratio(rows: list[dict], size: str) -> str:
    walls = {r["model"]: r["wall_s"] for r in rows if r["size"] == size and r["wall_s"]}
    if "lift" in walls and "meso-ltm" in walls:
        return f"{float(walls['lift']) / float(walls['meso-ltm']):.2f}"
    return "–"


def _bench_table(rows: list[dict]) -> str:
    sized = len({r["size"] for r in rows}) > 1
    ratios = {r["size"]: _ratio(rows, r["size"]) for r in rows}
    with_ratio = any(v != "–" for v in ratios.values())
    head = ((["size"] if sized else []) + ["model", "vehicles", "vehicle-link events", "wall s", "peak MiB"]
            + (["lift / meso-ltm"] if with_ratio else []))
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = ([r["size"] or "–"] if sized else []) + [
            f"`{r['model']}`", _int(r["vehicles"]), _int(r["vehicle_link_events"]), _num(r["wall_s"], 2),
            _num(r["peak_mib"], 1)]
        if with_ratio:
            cells.append(ratios[r["size"]] if r["model"] == "lift" else "")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _ratios_table(rows: list[dict]) -> str:
    lines = ["| size | vehicle-link events | lift / meso-ltm |", "|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['size']} | {_int(r['vehicle_link_events'])} | {_num(r['lift_over_meso_ltm'], 2)} |")
    return "\n".join(lines)


def table(path: Path, shown: str) -> str:
    if not path.is_file():
        raise PluginError(f"bench table: {shown} does not exist")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        header = reader.fieldnames or []
    if header == BENCH:
        return _bench_table(rows)
    if header == RATIOS:
        return _ratios_table(rows)
    raise PluginError(f"bench table: {shown} has the columns {header}, not a bench.csv's or a ratios.csv's")


def on_page_markdown(markdown, page, config, files):
    top = Path(config["config_file_path"]).parent
    return MARKER.sub(lambda m: table(top / m.group(1), m.group(1)), markdown)
