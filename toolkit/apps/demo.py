"""``toolkit demo``: the main job on the embedded ``synthdark`` benchmark, end to end.

Runs trackers {csrt, kcf} (plus ``nanotrack`` / ``siamapn`` when their weights are found) × every
runnable enhancer of {identity, darklighter, lime, zerodce} on the night twins, and each tracker
alone on the day twins; evaluates both (pysot convention); adds the day→night gap each enhancer
recovers; writes ``report.json``, the tables and the plots to ``OUT`` (default ``runs/demo``, or
``runs/demo/quick`` with ``--quick``: outside the tracked files), prints the gain table, checks the
scores against the committed report of the same grid (``results/synthdark[/quick]/report.json``,
:func:`check_against_stored`) and ends with the results site ``OUT/site/index.html`` (``toolkit
report``). ``--out results/synthdark`` refreshes the committed report itself. Trackers that crop their
own patches get the enhancer on the patches (``patch``, the paper's placement); the OpenCV
trackers get whole enhanced frames (``frame``: no seam in their search window; one enhancement per
frame serves both).

On a machine without ``../shared`` the published weights of the grid's learned plug-ins are fetched
first (:func:`fetch_grid_weights`, from their declared sources or ``$TOOLKIT_WEIGHTS_MIRROR``); with
no network the demo runs what it can and ends with the one command that adds the rest.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

from toolkit.evaluation.report import add_gap_recovered, compare_reports, evaluate, save_report
from toolkit.evaluation.tables import interval_caveat, to_terminal, write_tables
from toolkit.figures.plots import plot_report
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import ENHANCERS, TRACKERS, create_dataset
from toolkit.apps.report_site import ReportSource, build_site
from toolkit.run import PluginSpec, RunSpec, run

CORE_TRACKERS = ("csrt", "kcf")
LEARNED_TRACKERS = ("nanotrack", "siamapn")  # join when their weights are found
DEMO_ENHANCERS = ("identity", "darklighter", "lime", "zerodce")
#: ``--enhancers all``: the lineage after DarkLighter beside the paper's enhancers (issue #30's grid)
LINEAGE_ENHANCERS = ("identity", "darklighter", "zerodce", "zerodce_pp", "highlightnet", "ldenhancer", "lime")
#: --quick: two short sequences (a car whose light changes, a person): 211 frames per twin
QUICK_SEQUENCES = ("car09", "person03")
#: the committed reports of the default grid (``quick/`` for --quick) that every demo checks itself against
STORED = Path("results") / "synthdark"
DEFAULT_OUT = Path("runs") / "demo"
#: how far a stored score may move (absolute; 5 points on percentages) and still be the same demo
CHECK_TOLERANCE = 0.05
#: trackers whose every score (per sequence, per attribute, gains) the demo checks; the others' runs
#: are checked on their overall scores only. CSRT and NanoTrack turn a one-grey-level difference of an
#: enhanced frame (another CPU's rounding of the enhancers' convolutions, of onnxruntime's kernels)
#: into a lost or regained track on a sequence or two: measured on the full demo, up to 0.23 success
#: AUC on 1-3 of 16 sequences, 0.012 at most overall (docs/main_job.md); KCF repeated every
#: number there
EVERY_SCORE_CHECKED = ("kcf",)


def demo_enhancers(chosen: Optional[list[str]] = None) -> tuple[str, ...]:
    """The enhancers of the grid: the demo's four, ``["all"]`` for the lineage, or the names given."""
    if chosen is None:
        return DEMO_ENHANCERS
    if chosen == ["all"]:
        return LINEAGE_ENHANCERS
    for name in chosen:
        ENHANCERS.get(name)  # an unknown name: one line listing the known ones
    return tuple(chosen) if "identity" in chosen else ("identity", *chosen)  # the gains need the baseline


def demo_grid(trackers: Optional[list[str]] = None,
              enhancers: tuple[str, ...] = DEMO_ENHANCERS) -> tuple[list[RunSpec], list[RunSpec]]:
    """(night specs, day specs) of the demo for the trackers and enhancers runnable here."""
    if trackers is None:
        trackers = list(CORE_TRACKERS) + [t for t in LEARNED_TRACKERS if t in TRACKERS and TRACKERS.get(t).availability()[0]]
    enhancers = [e for e in enhancers if e in ENHANCERS and ENHANCERS.get(e).availability()[0]]
    night, day = [], []
    for tracker in trackers:
        mode = "patch" if PluginSpec("tracker", tracker).supports_patch else "frame"
        night += [RunSpec(tracker, e, mode=mode) for e in enhancers]
        day.append(RunSpec(tracker, "identity", mode=mode))
    return night, day


def fetch_grid_weights(trackers: Optional[list[str]] = None, progress: bool = True,
                       enhancers: tuple[str, ...] = DEMO_ENHANCERS) -> list[str]:
    """Fetch the published weights of the grid's plug-ins that cannot run here (saying so); return the
    ``name.tag`` of those still missing. After one failed download the rest are not tried: offline,
    each would wait for its own time-out."""
    wanted = [(TRACKERS, t) for t in (LEARNED_TRACKERS if trackers is None else trackers) if t in TRACKERS]
    wanted += [(ENHANCERS, e) for e in enhancers if e in ENHANCERS]
    missing, offline = [], False
    for registry, name in wanted:
        entry = registry.get(name)
        variant = entry.tags.get(entry.default_tag) if entry.default_tag else None
        if variant is None or not variant.sources or any(s.manual for s in variant.sources) or entry.availability()[0]:
            continue
        tag = f"{name}.{entry.default_tag}"
        if not offline:
            print(f"demo: no weights here for {tag}: fetching them", flush=True)
            try:
                variant.fetch(progress)
                continue
            except ToolkitError as exc:
                print(f"demo: {exc}", flush=True)
                offline = True
        missing.append(tag)
    return missing


def missing_note(missing: list[str]) -> str:
    """The line that names what the demo ran without and the one command that adds it."""
    return (f"demo: ran without {', '.join(missing)} (no weights here, no download); "
            f"`toolkit weights fetch {' '.join(missing)}` adds them, then run the demo again")


def demo(results: Path = Path("runs"), out: Optional[Path] = None, quick: bool = False, workers: int = 2,
         force: bool = False, trackers: Optional[list[str]] = None, progress: bool = True,
         enhancers: Optional[list[str]] = None) -> dict:
    """Run, evaluate and report the demo grid; return the night report (with ``gap_recovered``, and
    for the default grid ``stored_check``: whether it matched the committed report, None without one).
    ``enhancers``: the grid's enhancers instead of the demo's four (``["all"]``: the lineage); their
    report goes to ``runs/demo/lineage`` unless ``out`` says where."""
    start = time.perf_counter()
    grid_enhancers = demo_enhancers(enhancers)
    if out is None:
        out = DEFAULT_OUT if enhancers is None else DEFAULT_OUT / ("lineage" if enhancers == ["all"] else "chosen")
        out = out / "quick" if quick else out
    out = Path(out)
    stored = STORED / "quick" if quick else STORED
    missing = fetch_grid_weights(trackers, progress, grid_enhancers)
    night_specs, day_specs = demo_grid(trackers, grid_enhancers)
    subset = list(QUICK_SEQUENCES) if quick else None
    reports = {}
    for light, specs in (("day", day_specs), ("night", night_specs)):
        dataset = create_dataset("synthdark" if light == "night" else "synthdark_day").select(subset)
        names = sorted({s.tracker.name for s in specs}), sorted({s.enhancer.name for s in specs})
        print(f"== {dataset.name}: {len(dataset)} sequences, {dataset.num_frames} frames; "
              f"{', '.join(names[0])} × {', '.join(names[1])}", flush=True)
        run(dataset, specs, results, workers=workers, force=force, progress=progress)
        reports[light] = evaluate(dataset, Path(results) / dataset.name, runs=[s.run_name for s in specs])
    report = add_gap_recovered(reports["night"], reports["day"])
    out.mkdir(parents=True, exist_ok=True)
    save_report(report, out)
    save_report(reports["day"], out / "day")
    tables = write_tables(report, out)
    plot_report(report, out / "plots")
    print(to_terminal(tables["scores"], "scores"))
    print("gains on the night twins (gap rec.: share of the day→night gap recovered; every column in gains.md):")
    print(to_terminal(tables["gains"], "gains"))
    if interval_caveat(report["dataset"]["sequences"]):
        print(interval_caveat(report["dataset"]["sequences"]))
    index = build_site([ReportSource(out / "report.json", report, Path(results) / "synthdark", "synthdark")], [],
                       out / "site", log=lambda line: None)
    print(f"report, tables and plots: {out}  ({time.perf_counter() - start:.0f} s)")
    print(f"results site: {index.resolve()}")
    if missing:
        print(missing_note(missing))
    if enhancers is None and trackers is None and out.resolve() != stored.resolve():
        report["stored_check"] = check_against_stored(report, stored / "report.json")
    return report


def check_against_stored(report: dict, stored: Path) -> Optional[bool]:
    """Print whether the demo's scores equal the committed ones of its grid within
    :data:`CHECK_TOLERANCE` (the runs this machine could run; timings and curves left out; every
    score of the :data:`EVERY_SCORE_CHECKED` trackers' runs, the overall scores of the others');
    None where no stored report is here (an installed package without the repository's ``results/``)."""
    from toolkit.evaluation.schema import read_report

    if not stored.is_file():
        print(f"check: no stored report at {stored} to compare with")
        return None
    expected = read_report(stored)
    ran = set(report["runs"])
    unchecked = sorted(set(expected["runs"]) - ran)

    def scope(entry: dict) -> dict:
        every = entry["tracker"] in EVERY_SCORE_CHECKED
        return entry if every else {k: entry[k] for k in ("tracker", "enhancer", "overall") if k in entry}

    runs = {k: scope(v) for k, v in expected["runs"].items() if k in ran}
    gains = [row for row in expected.get("gains", []) if row["run"] in ran and row["tracker"] in EVERY_SCORE_CHECKED]
    current = {**report, "gains": [row for row in report.get("gains", []) if row["tracker"] in EVERY_SCORE_CHECKED]}
    problems = compare_reports(current, {**expected, "runs": runs, "gains": gains}, CHECK_TOLERANCE, curves=False)
    note = f" (not run here: {', '.join(unchecked)})" if unchecked else ""
    if problems:
        print(f"check FAILED against {stored}: {len(problems)} value(s) moved by more than {CHECK_TOLERANCE:g}{note}")
        for line in problems[:20]:
            print("  " + line)
        return False
    every = sum(report["runs"][k]["tracker"] in EVERY_SCORE_CHECKED for k in ran)
    print(f"check passed against {stored} within {CHECK_TOLERANCE:g}: every score of {every} run(s) "
          f"({', '.join(EVERY_SCORE_CHECKED)}), the overall scores of {len(ran) - every}{note}")
    return True
