"""``liftbench report``: the page a researcher attaches to a paper, for one run.

The page goes into the run folder (``RUN_DIR/report.md``, beside the figures it links), and
``results/<scenario>/report.md`` lists the newest report of each preset, so a report with
``--params calibrated`` keeps the paper one beside it. A scenario's report reads its newest
complete run with that preset and runs one only if there is none; a run folder is reported
as it is. On a sweep folder it writes ``SWEEP_DIR/report.md``: the bands, the metrics with
their confidence intervals over seeds, the pairwise tests and the pooled traffic states.
Wall times are left out: the models of a run share the machine, and ``liftbench bench``
measures them one at a time.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from . import analysis, measures, standstills, staging, store, workers
from .diagrams import fd
from .evaluate import Run, SweepRuns, compare, markdown_table, network_table
from .sweep_compare import compare_sweep
from .config import OSM_SUFFIXES
from .models import BASE_PERIOD
from .runner import execute, make_request
from .scenario_files import SCENARIO_SUFFIXES
from .views.gridlock import gridlock_map
from .views.ncurves import ncurves
from .views.timespace import timespace


def _runs(root: Path, scenario: str) -> dict[Path, Path]:
    """The complete runs of ``scenario`` under ``root``: resolved folder -> the path it was
    found by (its own name, or ``latest`` when that points at a run kept elsewhere)."""
    found: dict[Path, Path] = {}
    for manifest in sorted(Path(root, scenario).glob(f"*/{store.MANIFEST}")):
        folder = manifest.parent
        if folder.name.startswith("."):
            continue
        key = folder.resolve()
        if key not in found or found[key].name == store.LATEST:
            found[key] = folder
    return found


def newest_run(root: Path, scenario: str, preset: str) -> Path | None:
    """The newest complete run of ``scenario`` under ``root`` made with ``preset`` (its name)."""
    return store.newest([f for f in _runs(root, scenario).values() if store.read_manifest(f).get("preset") == preset])


def ensure_run(target: str, root: Path, preset: str, show_progress: bool) -> Path:
    """The run to report: ``target`` itself if it is a run folder, else the newest run of
    the scenario it names with ``preset``, made if there is none."""
    if (Path(target) / store.MANIFEST).is_file():
        return Path(target)
    if not (Path(target).suffix in SCENARIO_SUFFIXES or target.endswith(OSM_SUFFIXES)):
        store.check_run_path(target)
    request = make_request(target, None, None, None, preset, root)
    found = newest_run(root, request.scenario.name, request.preset)
    return found if found is not None else execute(request, show_progress).folder


REFERENCE_WORDS = {
    "micro": "SUMO's microscopic simulation",
    "lwr": "the exact kinematic-wave (LWR) solution of the lwr model, on the FD of the preset's LIFT parameters",
}


def reference_words(model: str, manifest: dict) -> str:
    """What a reference is, in words; micro's with the action step and lane-change
    parameters its run used (the merge of the lane drop depends on them)."""
    words = REFERENCE_WORDS.get(model, f"the {model} model")
    micro = (manifest.get("params") or {}).get("micro") if model == "micro" else None
    if isinstance(micro, dict):
        changes = micro.get("lane_change") or {}
        lane_change = ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}"
                                for k, v in changes.items()) if isinstance(changes, dict) else ""
        words += f" (action step {micro.get('action_step', '?')} s, lane changing: {lane_change or 'SUMO defaults'})"
    return words


def write_report(target: str, root: Path, agg: float = 300, fd_agg: float = 60, ref: str | None = None,
                 threshold: float = 60, show_progress: bool = True, preset: str = "paper") -> Path:
    """``ref`` None: the scenario's reference model; the other reference, where it ran, gets
    its own table. The periods are checked before a run that may be needed starts. Returns
    the page in the run folder; ``results/<scenario>/report.md`` is updated to list it."""
    measures.check_period(agg, BASE_PERIOD, "--agg")
    measures.check_period(fd_agg, BASE_PERIOD, "--fd-agg")
    run = Run.load(ensure_run(target, root, preset, show_progress))
    models = run.manifest["models"]
    ref = ref or run.reference
    has_ref = ref in models
    views = _draw_views(run, agg, fd_agg, ref if has_ref else None, threshold)
    cmp, fdr = views.get("compare"), views["fd"]
    m = run.manifest
    page = run.folder / "report.md"
    rel = lambda path: Path(os.path.relpath(path, page.parent)).as_posix()  # noqa: E731
    lines = [
        f"# liftbench report: {m['scenario']}",
        "",
        f"Run `{m['run_id']}`: scenario `{m['scenario_source']}`, seed {m['seed']}, horizon {m['horizon_s']:g} s, "
        f"parameter preset `{m['preset']}`, models {', '.join(models)}. (Wall times: `liftbench bench`, "
        "which runs each model alone; here they shared the machine.)",
        "",
    ]
    if run.failed:
        lines += ["## Models that failed in this run", "",
                  "They have no results below; their logs are kept in the run folder.", "",
                  *[f"- `{model}` (logs: `{model}.failed/`): {error}" for model, error in run.failed.items()], ""]
    notes = m.get("notes") or []
    if notes:
        lines += ["## What to know before reading the numbers", "", *[f"- {n}" for n in notes], ""]
    if cmp is not None:
        lines += [
            f"## Link density against {ref} ({agg / 60:g}-minute aggregation)",
            "",
            f"Reference: `{ref}`, {reference_words(ref, m)}"
            + (" (the scenario's reference)." if ref == run.reference else " (chosen with --ref)."),
            "",
            f"Edges shown: {cmp.selection.reason}.",
            "",
            f"![density]({rel(cmp.figures[0])})",
            "",
            f"RMSE, MAE and bias in veh/km against {ref} (negative bias: congestion underestimated); onset and "
            f"dissipation are the first and last interval above {threshold:g} veh/km, in minutes; "
            "dissipation_censored: still congested at the end of the run, so the dissipation time is only a "
            "lower bound (and no difference is given).",
            "",
            markdown_table(cmp.metrics.drop(columns="reference")),
        ]
        for other in run.references(ref)[1:]:
            table = analysis.density_metrics(run.aggregated(models, cmp.selection.edges, agg), other, threshold)
            lines += [
                f"### The same against {other}",
                "",
                f"`{other}`: {reference_words(other, m)}.",
                "",
                markdown_table(table),
            ]
        lines += [
            f"### The whole network ({cmp.network['edges'].iloc[0]} edges)",
            "",
            f"Per-edge density RMSE against {ref} (median, 90th percentile, max; veh/km), vehicle-hours (VHT) "
            "and vehicle-kilometres (VKT) travelled, and the space-mean speed VKT / VHT.",
            "",
            markdown_table(cmp.network),
            f"![heat map]({rel(cmp.heatmaps[0])})",
            "",
            *_gridlock_section(run, agg, ref, threshold, rel),
            "### Mean travel time per route",
            "",
            markdown_table(analysis.travel_time_summary(cmp.travel_times)),
        ]
    else:
        lines += [f"(No `{ref}` run in this folder: the comparison against it is left out.)", ""]
    space_folder, space_figures, _ = views["timespace"]
    count_folder, count_figures = views["ncurves"]
    lines += [
        f"## Where and when the queues are: time-space diagram ({agg / 60:g}-minute density)",
        "",
        f"Along the route most vehicles take ({space_folder.name.split('-', 2)[2]}); each model beside its "
        "difference to the reference (red: denser). A queue spilling back is a dark region reaching down.",
        "",
        *[f"![time-space]({rel(p)})" for p in space_figures if p.suffix == ".png"],
        "",
        "## Cumulative counts at each edge's ends (N-curves)",
        "",
        "Solid: vehicles in at the upstream end, dashed: out at the downstream end, drawn oblique (less a "
        "constant flow); the vertical gap is the vehicles on the edge. From each model's 60 s edge counts.",
        "",
        *[f"![N-curves]({rel(p)})" for p in count_figures if p.suffix == ".png"],
        "",
        f"The numbers: `{rel(space_folder / 'timespace.csv')}`, `{rel(count_folder / 'ncurves.csv')}`.",
        "",
        f"## Traffic states against the fundamental diagram ({fd_agg:g}-s states)",
        "",
        f"Edges shown: {fdr.selection.reason}.",
        "",
        *[f"![{p.stem}]({rel(p)})" for p in fdr.figures if p.suffix == ".png"],
        "",
        "share_above: fraction of states more than 5 % of capacity above the FD; excess and RMSE in veh/h.",
        "",
        markdown_table(fdr.metrics, digits=3),
        "## Parameters",
        "",
        "```yaml",
        yaml.safe_dump(m["params"], sort_keys=False).rstrip(),
        "```",
        "",
        *_versions(m),
    ]
    staging.write_text(page, "\n".join(lines))
    home = run.folder.parent  # <root>/<scenario>/ of the store the run was found in or given from
    if home.name == m["scenario"]:
        write_index(home.parent, m["scenario"])
    return page


def _draw_views(run: Run, agg: float, fd_agg: float, ref: str | None, threshold: float) -> dict:
    """The report's figures and tables, each view in a worker process of its own, as many at
    once as there are cores (they read the run and write their own folders; drawing is most
    of a report's time): fd, timespace, ncurves and, with a reference, compare."""
    views = {"fd": (fd, (run, fd_agg, None, None)),
             "timespace": (timespace, (run, None, None, ref, agg)),
             "ncurves": (ncurves, (run, None, None, ref))}
    if ref is not None:
        views = {"compare": (compare, (run, agg, ref, None, threshold)), **views}
    return workers.run_tasks(dict(sorted(views.items(), key=lambda kv: kv[0] != "fd")))


def _gridlock_section(run: Run, agg: float, ref: str, threshold: float, rel) -> list[str]:
    """Where and since when SUMO's models deadlocked, their map, and the network table over
    the time before the first deadlock (nothing if none did)."""
    if not run.gridlock:
        return []
    _, figures = gridlock_map(run)
    onset = standstills.first_deadlock(run.gridlock)
    if onset < agg:
        table = [f"The first deadlock began at {onset:g} s, within the first {agg:g}-s period: there is no time "
                 "before it to compare.", ""]
    else:
        network = network_table(run, agg, ref, run.models(None), threshold, until_gridlock=True)[3]
        table = [f"The whole network over 0-{run.until_gridlock(agg):g} s, before the first deadlock "
                 "(`compare --until-gridlock`):", "", markdown_table(network)]
    return [
        "### Deadlocks",
        "",
        f"Vehicles that stood still for more than {standstills.DEADLOCK:g} s at the horizon: with teleporting off, "
        "a deadlock at junctions, not congestion a mesoscopic model should reproduce. Red: the edges they stand on "
        "and the junctions they wait at.",
        "",
        *[f"- {line}" for line in run.gridlock_lines(None)],
        "",
        *[f"![deadlocks]({rel(p)})" for p in figures if p.suffix == ".png"],
        "",
        *table,
    ]


def write_index(root: Path, scenario: str) -> Path:
    """``results/<scenario>/report.md``: a link to the newest report of each preset."""
    by_preset: dict[str, list[Path]] = {}
    for folder in _runs(root, scenario).values():
        if (folder / "report.md").is_file():
            by_preset.setdefault(store.read_manifest(folder).get("preset", "?"), []).append(folder)
    index = Path(root) / scenario / "report.md"
    lines = [f"# liftbench reports: {scenario}", "", "The newest report of each parameter preset:", ""]
    for preset, folders in sorted(by_preset.items()):
        link = Path(os.path.relpath(store.newest(folders) / "report.md", index.parent)).as_posix()
        lines.append(f"- `{preset}`: [{link}]({link})")
    staging.write_text(index, "\n".join(lines) + "\n")
    return index


def write_sweep_report(folder: Path, agg: float = 300, fd_agg: float = 60, ref: str | None = None,
                       threshold: float = 60) -> Path:
    """``SWEEP_DIR/report.md`` for a sweep's completed runs."""
    measures.check_period(agg, BASE_PERIOD, "--agg")
    measures.check_period(fd_agg, BASE_PERIOD, "--fd-agg")
    runs = SweepRuns.load(Path(folder))
    first = runs.runs[0]
    ref = ref or first.reference
    cmp = compare_sweep(runs, agg, ref, None, threshold)
    fdr = fd(first, fd_agg, None, None, pooled=runs)
    page = Path(folder) / "report.md"
    rel = lambda path: Path(os.path.relpath(path, page.parent)).as_posix()  # noqa: E731
    m = first.manifest
    seeds = sorted({r.manifest["seed"] for r in runs.runs})
    rmse = cmp.summary[(cmp.summary["metric"] == "rmse") & (cmp.summary["series"].str.split(" [", regex=False).str[0] != ref)]
    rmse = rmse.drop(columns="metric")
    lines = [
        f"# liftbench sweep report: {m['scenario']}",
        "",
        f"Sweep `{Path(folder).resolve().name}`: scenario `{m['scenario_source']}`, {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), "
        f"presets {', '.join(runs.presets)}, horizon {m['horizon_s']:g} s, models {', '.join(m['models'])}.",
        "",
        *([f"Left out (not complete): {', '.join(runs.missing)}.", ""] if runs.missing else []),
        f"## Link density against {ref} over seeds ({agg / 60:g}-minute aggregation)",
        "",
        f"Each seed is compared with the same seed's `{ref}` ({REFERENCE_WORDS.get(ref, f'the {ref} model')}). "
        f"Lines: mean density over the seeds; bands: 5th to 95th percentile of the seeds. Edges shown: "
        f"{cmp.selection.reason}.",
        "",
        f"![density bands]({rel(cmp.figures[0])})",
        "",
        "Density RMSE (veh/km): mean, standard deviation and 95 % confidence interval of the mean over seeds "
        "(Student's t); `(network)` is over every edge and interval.",
        "",
        markdown_table(rmse),
        "Pairwise, on RMSE: the share of seeds on which `a` is lower than `b`, the mean of a - b, and the "
        "two-sided Wilcoxon signed-rank p-value of the paired differences.",
        "",
        markdown_table(cmp.pairwise, digits=4),
        f"Every metric (MAE, bias, peak, minutes congested) with its interval: `{rel(cmp.folder / 'metrics_ci.csv')}`.",
        "",
        f"## Traffic states of every seed against the fundamental diagram ({fd_agg:g}-s states)",
        "",
        *[f"![{p.stem}]({rel(p)})" for p in fdr.figures if p.suffix == ".png" and p.stem == "fd-overlay"],
        "",
        markdown_table(fdr.metrics, digits=3),
        *_versions(m),
    ]
    staging.write_text(page, "\n".join(lines))
    return page


def _versions(manifest: dict) -> list[str]:
    """The page's last section: package and SUMO versions and the git revision of the run."""
    return ["## Versions", "", "```yaml",
            yaml.safe_dump({**manifest["versions"], "git_revision": manifest["git_revision"]}, sort_keys=False).rstrip(),
            "```", ""]
