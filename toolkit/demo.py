"""``toolkit demo``: the main job on data the code renders itself, end to end.

Runs every OpenCV tracker with every enhancer that is runnable here on the rendered day and night
sequences, evaluates both (pysot convention), writes reports, tables and plots, and prints the
scores and how much of each tracker's daylight score is lost at night. It needs no download.
"""

from __future__ import annotations

from pathlib import Path

from toolkit.evaluation.report import evaluate, save_report
from toolkit.evaluation.tables import to_markdown, write_tables
from toolkit.plots import plot_report
from toolkit.registry import ENHANCERS, create_dataset
from toolkit.runner import RunSpec, run

DEMO_TRACKERS = ("csrt", "kcf", "mosse", "mil")


def demo(results: Path = Path("runs"), workers: int = 1, force: bool = False) -> int:
    enhancers = [e.name for e in ENHANCERS if e.availability()[0]]
    specs = [RunSpec(t, e) for t in DEMO_TRACKERS for e in enhancers]
    reports = {}
    for night in (False, True):
        dataset = create_dataset("rendered", night=night)
        print(f"== {dataset.name}: {len(dataset)} sequences, {dataset.num_frames} frames, "
              f"{len(specs)} runs ({', '.join(DEMO_TRACKERS)} × {', '.join(enhancers)})")
        run(dataset, specs, results, workers=workers, force=force)
        runs_dir = Path(results) / dataset.name
        report = evaluate(dataset, runs_dir, runs=[s.run_name for s in specs])
        save_report(report, runs_dir)
        tables = write_tables(report, runs_dir)
        plot_report(report, runs_dir / "plots")
        print(to_markdown(tables["scores"]))
        if len(tables["gains"]):
            print(to_markdown(tables["gains"]))
        reports[night] = report
    print("== day → night (success AUC, identity enhancer)")
    for tracker in DEMO_TRACKERS:
        day = reports[False]["runs"][f"{tracker}_identity"]["overall"]["success_auc"]
        night = reports[True]["runs"][f"{tracker}_identity"]["overall"]["success_auc"]
        print(f"  {tracker:<6} day {day:.3f}  night {night:.3f}  ({(night - day) / day * 100:+.1f} %)")
    print(f"reports, tables and plots: {Path(results) / 'rendered'} and {Path(results) / 'rendered_night'}")
    return 0
