"""Builds the static results site from reports, the result folders behind them and comparisons.

Layout of a site (every path relative, so it opens from ``file://`` and can be copied anywhere)::

    index.html                 overview of the first report (or the first comparison)
    sequences.html             its per-sequence table; seq/<name>.html one page per sequence
    plots/*.svg  img/<seq>/*.jpg
    r-<label>/...              the same for every further report
    compare-<label>/index.html a ``toolkit compare`` result: forest plot and table
    static/site.css  static/site.js

Every name read from a report.json or run.json (run, tracker, enhancer, dataset, sequence,
attribute) passes the toolkit's one file-name rule (:func:`toolkit.core.io.safe_component`) before
any path is built from it, and every name becomes a file name of the site through :func:`file_name`
only. On the pages every such name is isolated (``<bdi>``, or U+2068…U+2069 inside attributes and
the title), so a right-to-left override in it cannot reorder the text around it.

Each file is written as soon as it is made into a staging folder beside the site
(:mod:`toolkit.apps.report_site.staging`), which is swapped in whole at the end, so an interrupted build
leaves the previous site as it was and a build holds one file in memory, not the site; a lock file
beside it (``.<site>.lock``) refuses a second build into the same folder while one runs. A report
with many attributes gets curves for the ``attribute_plots`` attributes with the most sequences
(every attribute stays in the tables), so its build time is bounded too.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from markupsafe import Markup

from toolkit.core.errors import ToolkitError
from toolkit.core.io import file_name, safe_component
from toolkit.core.locks import ExclusiveLock
from toolkit.core.plugin_spec import PluginSpec
from toolkit.evaluation import per_sequence, schema
from toolkit.evaluation.conventions import metric_definitions
from toolkit.figures.plots import CURVES, largest_attributes
from toolkit.apps.report_site import figures, frames
from toolkit.apps.report_site.limits import ATTRIBUTE_PLOTS, SCRUB_FRAMES, STRIP_FRAMES
from toolkit.apps.report_site.staging import StagedSite, check_target
from toolkit.evaluation.metrics import NORM_PRECISION, PRECISION, SUCCESS

PACKAGE = Path(__file__).resolve().parent



@dataclass
class ReportSource:
    """One ``report.json`` and the folder of run folders it was scored from (None: not found)."""

    path: Path
    report: dict
    results: Optional[Path]
    label: str = ""
    #: per run, the enhancer its run.json records, validated (:func:`_run_enhancer`)
    enhancers: dict = field(default_factory=dict)


@dataclass
class CompareSource:
    path: Path
    result: dict
    label: str = ""


@dataclass
class Page:
    path: str  # relative to the site root
    template: str
    context: dict = field(default_factory=dict)


def _has_runs(folder: Path, report: dict) -> bool:
    return folder.is_dir() and all((folder / run).is_dir() for run in report.get("runs", {}))


def resolve_sources(items: list[Path], results: Optional[list[Path]] = None,
                    default_results: Path = Path("runs")) -> tuple[list[ReportSource], list[CompareSource]]:
    """Reports and comparisons from paths given on the command line.

    Each item is a ``report.json`` / ``compare.json`` or a folder holding one. The result folders
    of the i-th report are ``results[i]`` when given, else the report's own folder when it holds a
    folder per run (``toolkit eval``'s default), else ``default_results/<dataset>`` (``toolkit
    run``'s default), else none: that report's site has no frames and no IoU curves."""
    reports, compares = [], []
    for item in items:
        item = Path(item)
        if item.is_dir():
            for name in ("report.json", "compare.json"):
                if (item / name).is_file():
                    item = item / name
                    break
            else:
                raise ToolkitError("no report.json or compare.json in this folder", item)
        data = schema.read_json(item, "report")
        if schema.is_comparison(data):
            compares.append(CompareSource(item, schema.check_comparison(data, item)))
        else:
            reports.append(ReportSource(item, check_names(schema.check_report(data, item), item), None))
    if results and len(results) > len(reports):
        raise ToolkitError(f"{len(results)} --results folders for {len(reports)} report(s)")
    for i, source in enumerate(reports):
        if results and i < len(results):
            if not _has_runs(Path(results[i]), source.report):
                raise ToolkitError(f"no run folder for every run of {source.path} "
                                   f"({', '.join(source.report['runs'])})", results[i])
            source.results = Path(results[i])
            continue
        for candidate in (source.path.parent, Path(default_results) / source.report["dataset"].get("name", "")):
            if _has_runs(candidate, source.report):
                source.results = candidate
                break
    _label(reports, lambda s: s.report["dataset"].get("name") or s.path.parent.name)
    _label(compares, lambda s: f"{s.result['metric']}-{s.path.parent.name}")
    return reports, compares


def _label(sources: list, base: Callable) -> None:
    """A distinct label per source (its folder name in the site): a numbered one skips labels already
    taken, so ``rendered``, ``rendered-2``, ``rendered`` stay three."""
    taken: set[str] = set()
    for source in sources:
        label = file_name(base(source) or "report")
        candidate, n = label, 1
        while candidate in taken:
            n += 1
            candidate = f"{label}-{n}"
        source.label = candidate
        taken.add(candidate)


def _check_name(name, where: str, what: str, path: Path, bounded: bool = True) -> None:
    """``name``, read at field ``where`` of the file ``path``, through the one file-name rule
    (:func:`toolkit.core.io.safe_component`), else one line naming the file and the field.
    ``bounded``: the name is one of a run's folders or files, so it keeps the runner's length bound;
    other names may be long (:func:`file_name` shortens them)."""
    try:
        safe_component(name, what, **({} if bounded else {"max_bytes": None}))
    except ToolkitError as exc:
        raise ToolkitError(f"{where}: {exc.message}", path) from None


def check_names(report: dict, path: Path) -> dict:
    """``report`` (checked by :mod:`toolkit.evaluation.schema`) if every name in it passes
    :func:`_check_name`, before the site builds any path from one: the dataset's, the runs' (bounded,
    as the folders and files ``toolkit run`` wrote), their sequences', trackers', enhancers' and
    attributes' (which may be long)."""
    passed: set[tuple[str, bool]] = set()

    def check(name, where: str, what: str, bounded: bool) -> None:
        if (name, bounded) not in passed:  # a sequence name recurs in every run: check it once
            _check_name(name, where, what, path, bounded)
            passed.add((name, bounded))

    check(report["dataset"]["name"], "dataset.name", "dataset", True)
    if "day_report" in report:
        check(report["day_report"]["dataset"], "day_report.dataset", "dataset", True)
    for attribute in report.get("attribute_sequences", {}):
        check(attribute, "attribute_sequences", "attribute", False)
    for run, r in report["runs"].items():
        check(run, "runs", "run", True)
        check(r["tracker"], f"runs.{run}.tracker", "tracker", False)
        if r["enhancer"] is not None:
            check(r["enhancer"], f"runs.{run}.enhancer", "enhancer", False)
        for sequence in [*r["per_sequence"], *r.get("length_adjustments", {})]:
            check(sequence, f"runs.{run}.per_sequence", "sequence", True)
        for attribute in r["attributes"]:
            check(attribute, f"runs.{run}.attributes", "attribute", False)
    for i, g in enumerate(report["gains"]):
        check(g["tracker"], f"gains[{i}].tracker", "tracker", False)
        check(g["enhancer"], f"gains[{i}].enhancer", "enhancer", False)
        check(g["subset"], f"gains[{i}].subset", "attribute", False)
    return report


# -- formatting --------------------------------------------------------------------------------------
def isolated(name) -> Markup:
    """``name`` (a run, tracker, enhancer, dataset, sequence, attribute, label or path, all supplied
    by the user) as escaped HTML in a ``<bdi>``: a right-to-left override or other bidi control in
    it reorders only its own text, never the page's around it."""
    return Markup("<bdi>%s</bdi>") % str(name)


def isolated_text(name) -> str:
    """``name`` between FIRST STRONG ISOLATE and POP DIRECTIONAL ISOLATE (U+2068, U+2069), the
    plain-text ``<bdi>``, for where no element can go: an attribute's value, the page title."""
    return f"\u2068{name}\u2069"


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def cell(value, kind: str = "score", href: Optional[str] = None, heat: bool = False, interval=None) -> dict:
    """A table cell: display text, sort key (numbers sort as numbers; missing values last), style. A
    string is a name (a list: several), shown :func:`isolated`."""
    if isinstance(value, list):
        return {"text": Markup(" ").join(isolated(v) for v in value), "sort": " ".join(value), "href": href,
                "style": None}
    if isinstance(value, str):
        return {"text": isolated(value), "sort": value, "href": href, "style": None}
    if not _finite(value):
        return {"text": "–", "sort": "", "href": href, "style": None}
    text = {"score": f"{value:.3f}", "gain": f"{value:+.3f}", "pct": f"{value:+.2f} %", "share": f"{100 * value:.0f} %",
            "ms": f"{value:.1f}", "fps": f"{value:.1f}", "int": f"{value:d}" if isinstance(value, int) else f"{value:g}",
            "ratio": f"{value:.3f}"}[kind]
    if interval:
        text += " [" + ", ".join(f"{v:+.3f}" for v in interval) + "]"
    style = None
    if heat:  # red (0) to green (1): the eye finds lost tracks before reading a number
        hue = 120 * min(1.0, max(0.0, value))
        style = f"background:hsl({hue:.0f},62%,78%)"
    return {"text": text, "sort": repr(float(value)), "href": href, "style": style}


def table(table_id: str, columns: list[tuple[str, str]], rows: list[list[dict]], caption: str = "") -> dict:
    """``columns``: (label, "number" | "text"); every row a list of :func:`cell` dicts."""
    return {"id": table_id, "caption": caption, "rows": rows, "row_data": None,
            "columns": [{"label": label, "type": kind} for label, kind in columns]}


# -- the pages of one report -------------------------------------------------------------------------
def scores_table(report: dict) -> dict:
    has_gap = any("gap_recovered" in r for r in report["runs"].values())
    columns = [("run", "text"), ("tracker", "text"), ("enhancer", "text"), ("success AUC", "number"),
               ("precision @20 px", "number"), ("norm. prec. @0.20", "number"), ("FPS", "number"),
               ("enhancer ms", "number"), ("tracker ms", "number"), ("enhancer share", "number")]
    if has_gap:
        columns += [("gap recovered (success)", "number"), ("gap recovered (precision)", "number")]
    rows = []
    for name, run in sorted(report["runs"].items(), key=lambda kv: -kv[1]["overall"][SUCCESS.key]):
        o = run["overall"]
        enh, trk = o.get("enhancer_ms"), o.get("tracker_ms")
        share = enh / (enh + trk) if _finite(enh) and _finite(trk) and enh + trk > 0 else None
        row = [cell(name), cell(run["tracker"]), cell(run["enhancer"] or ""), cell(o[SUCCESS.key]),
               cell(o[PRECISION.key]), cell(o.get(NORM_PRECISION.key)), cell(o.get("fps"), "fps"),
               cell(enh, "ms"), cell(trk, "ms"), cell(share, "share")]
        if has_gap:
            gap = run.get("gap_recovered", {})
            row += [cell(gap.get(SUCCESS.key), "ratio"), cell(gap.get(PRECISION.key), "ratio")]
        rows.append(row)
    return table("scores", columns, rows, "Every run over all sequences (OPE); FPS, ms per frame and the enhancer's share of the frame time: "
                                         "mean over frames 1…n−1")


def gains_table(report: dict) -> dict:
    """The paper's Table I: per enhancer run, the scores and their gain over the tracker's baseline."""
    rows_in = [g for g in report.get("gains", []) if g["subset"] == "ALL"]
    has_gap = any("gap_recovered_success" in g for g in rows_in)
    columns = [("run", "text"), ("tracker", "text"), ("enhancer", "text"), ("baseline", "text"),
               ("success", "number"), ("Δ success [95 % interval]", "number"), ("Δ success %", "number"),
               ("precision", "number"), ("Δ precision [95 % interval]", "number"), ("Δ precision %", "number")]
    if has_gap:
        columns += [("gap recovered (success)", "number"), ("gap recovered (precision)", "number")]
    rows = []
    for g in rows_in:
        row = [cell(g["run"]), cell(g["tracker"]), cell(g["enhancer"]), cell(g["baseline"]), cell(g[SUCCESS.key]),
               cell(g[SUCCESS.key] - g["baseline_success_auc"], "gain", interval=g.get("success_gain_ci95")),
               cell(g["success_gain_pct"], "pct"), cell(g[PRECISION.key]),
               cell(g[PRECISION.key] - g["baseline_precision_20px"], "gain", interval=g.get("precision_gain_ci95")),
               cell(g["precision_gain_pct"], "pct")]
        if has_gap:
            row += [cell(g.get("gap_recovered_success"), "ratio"), cell(g.get("gap_recovered_precision"), "ratio")]
        rows.append(row)
    return table("gains", columns, rows, "Gain over each tracker's run without enhancement (paper Table I); "
                                         "95 % intervals: paired BCa bootstrap over sequences")


def attributes_table(report: dict) -> dict:
    """The paper's Table II: per attribute, each run's scores without and with its enhancer."""
    counts = report.get("attribute_sequences", {})
    columns = [("attribute", "text"), ("sequences", "number"), ("run", "text"), ("success without", "number"),
               ("success with", "number"), ("Δ success %", "number"), ("precision without", "number"),
               ("precision with", "number"), ("Δ precision %", "number")]
    rows = [[cell(g["subset"]), cell(counts.get(g["subset"]), "int"), cell(g["run"]), cell(g["baseline_success_auc"]),
             cell(g[SUCCESS.key]), cell(g["success_gain_pct"], "pct"), cell(g["baseline_precision_20px"]),
             cell(g[PRECISION.key]), cell(g["precision_gain_pct"], "pct")]
            for g in report.get("gains", []) if g["subset"] != "ALL"]
    return table("attributes", columns, rows, "Per attribute, without and with each enhancer (paper Table II)")


def repeats_table(report: dict) -> dict:
    """Repeated runs of one configuration (:mod:`toolkit.evaluation.repeats`): mean ± standard deviation
    and the range of each score."""
    columns = [("configuration", "text"), ("runs", "text"), ("success AUC", "number"), ("± sd", "number"),
               ("range", "text"), ("precision @20 px", "number"), ("± sd ", "number"), ("range ", "text")]
    rows = []
    for label, entry in report.get("repeats", {}).items():
        row = [cell(label), cell(entry["runs"])]
        for key in (SUCCESS.key, PRECISION.key):
            spread = entry["overall"][key]
            row += [cell(spread["mean"]), cell(spread["std"]), cell(f"{spread['min']:.3f} – {spread['max']:.3f}")]
        rows.append(row)
    return table("repeats", columns, rows, "Runs of one configuration repeated (same run.json configuration, or "
                                          "pytracking's run numbers): mean ± sample standard deviation, range")


def per_sequence_tables(report: dict, attributes: dict[str, list[str]], linked: set[str]) -> list[dict]:
    """Every run's success, precision and FPS on each sequence; the success table's rows carry the
    statistics pytracking's hard-sequence filters compare (:data:`per_sequence.HARD_FILTERS`)."""
    runs = list(report["runs"])
    names = sorted(next(iter(report["runs"].values()))["per_sequence"]) if runs else []
    out = []
    for metric, title, kind in ((SUCCESS.key, "success AUC", "score"), (PRECISION.key, "precision @20 px", "score"),
                                ("fps", "frames per second (enhancer and tracker)", "fps")):
        columns = [("sequence", "text"), ("attributes", "text")] + [(run, "number") for run in runs]
        rows = [[cell(n, href=f"seq/{file_name(n)}.html" if n in linked else None), cell(attributes.get(n, []))]
                + [cell(report["runs"][r]["per_sequence"][n].get(metric), kind, heat=kind == "score") for r in runs]
                for n in names]
        out.append(table(f"per-sequence-{metric}", columns, rows, f"{title} of every run on each sequence"))
    out[0]["row_data"] = [{k: repr(v) for k, v in per_sequence.statistics(
        [report["runs"][r]["per_sequence"][n][SUCCESS.key] for r in runs]).items()} for n in names]
    return out


def hard_filter_choices() -> list[dict]:
    """The site's hard-sequence filter menu, from the one definition of the filters."""
    return [{"mode": mode, "statistic": rule.statistic, "below": rule.below,
             "label": rule.description.format(threshold="T", metric="success AUC"), "pytracking": rule.pytracking}
            for mode, rule in per_sequence.HARD_FILTERS.items()]


def _sequence_attributes(report: dict, dataset) -> dict[str, list[str]]:
    if dataset is not None:
        return {s.name: sorted(a for a, v in s.attributes.items() if v) for s in dataset.sequences}
    return {}


def _run_meta(results: Optional[Path], run: str) -> dict:
    """The run.json of ``run`` ({} without one), its names through the one file-name rule."""
    path = results / run / "run.json" if results else None
    if path and path.is_file():
        meta = schema.read_json(path, "run.json")
        if not isinstance(meta, dict):
            raise ToolkitError("not a run.json written by `toolkit run` (not a JSON object)", path)
        for key in ("dataset", "tracker", "enhancer"):
            if meta.get(key) is not None:
                _check_name(meta[key], key, key, path)
        return meta
    return {}


def _run_enhancer(source: ReportSource, run: str) -> Optional[PluginSpec]:
    """The enhancer that ``run`` recorded in its run.json (else the report's name for it), validated
    before anything is written: a registered enhancer, parameters its constructor admits. None for the
    identity."""
    from toolkit.core.registry import ENHANCERS

    meta = _run_meta(source.results, run)
    name = meta.get("enhancer", source.report["runs"][run]["enhancer"])
    if name is None or name == "identity":
        return None
    where = source.results / run / "run.json" if meta else source.path
    if not isinstance(name, str) or name not in ENHANCERS:
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:56] + "...'"
        raise ToolkitError(f"run {run}: enhancer {shown} is not a registered enhancer (`toolkit list enhancers`)",
                           where)
    try:
        return PluginSpec.from_record("enhancer", {**meta, "enhancer": name}).validated()
    except ToolkitError as exc:
        raise ToolkitError(f"run {run}: {exc.message}", where) from None


def build_report_pages(source: ReportSource, prefix: str, files: StagedSite, nav: list,
                       strip: int = STRIP_FRAMES, scrub: int = SCRUB_FRAMES, log=print,
                       attribute_plots: int = ATTRIBUTE_PLOTS) -> list[Page]:
    """The pages of one report under ``prefix`` (``""`` or ``r-<label>/``); pictures go into ``files``."""
    report = source.report
    styles = figures.run_styles(report)
    attributes_plotted = largest_attributes(report, attribute_plots)
    unplotted = len(report.get("attribute_sequences", {})) - len(attributes_plotted)
    if unplotted:
        log(f"report {source.path}: curves for {len(attributes_plotted)} of "
            f"{len(attributes_plotted) + unplotted} attributes (those with the most sequences; "
            "--attribute-plots N draws more); every attribute is in the tables")
    groups = ["ALL"] + attributes_plotted
    plots = []
    for group in groups:
        for kind in CURVES:
            name = f"plots/{kind}_{file_name(group)}.svg"
            files[prefix + name] = figures.curve_svg(report, group, kind).encode()
            plots.append({"src": name, "alt": f"{kind.replace('_', ' ')} plot, {isolated_text(group)}", "group": group})
    radar = figures.radar_svg(report)
    if radar is not None:
        files[prefix + "plots/radar_success.svg"] = radar.encode()
    light_plots = []  # the overview's panel "by the light on the target" (reports of eval --by light)
    for stem, svg in figures.light_svgs(report).items():
        files[prefix + f"plots/{stem}.svg"] = svg.encode()
        light_plots.append({"src": f"plots/{stem}.svg", "alt": stem.replace("_", " ")})

    dataset, why_not = (None, "no result folders found (pass --results)") if source.results is None else \
        frames.load_report_dataset(report)
    if dataset is not None:
        expected = report["dataset"].get("frames")
        if expected is not None and dataset.num_frames != expected:
            dataset, why_not = None, (f"the dataset found here has {dataset.num_frames} frames, the report "
                                      f"{expected}: not the one it was scored on")
    if why_not:
        log(f"report {source.path}: no sequence pages: {why_not}")
    attributes = _sequence_attributes(report, dataset)
    legend = [{"run": run, "index": i, "colour": styles[run][2], "dash": styles[run][3]}
              for i, run in enumerate(report["runs"])]
    sequence_pages: list[Page] = []
    if dataset is not None:
        dataset.prepare(progress=False)
        for seq in dataset.sequences:
            page = _sequence_page(source, seq, dataset, prefix, files, legend, strip, scrub, log)
            if page is not None:
                sequence_pages.append(page)
    linked = {p.context["sequence"] for p in sequence_pages}
    common = {"report": report, "label": source.label, "source_path": str(source.path), "nav": nav,
              "results_dir": str(source.results) if source.results else None, "why_no_frames": why_not}
    pages = [Page(prefix + "index.html", "overview.html",
                  {**common, "scores": scores_table(report), "gains": gains_table(report),
                   "attributes": attributes_table(report), "repeats": repeats_table(report), "plots": plots,
                   "definitions": metric_definitions(report),
                   "light_plots": light_plots, "unplotted_attributes": unplotted,
                   "radar": "plots/radar_success.svg" if radar is not None else None}),
             Page(prefix + "sequences.html", "sequences.html",
                  {**common, "tables": per_sequence_tables(report, attributes, linked),
                   "hard_filters": hard_filter_choices()})]
    for page in sequence_pages:
        page.context.update(common)
    return pages + sequence_pages


def _fit(width: int, height: int, side: int) -> list[int]:
    """The size :func:`frames.thumbnail` gives a ``width`` × ``height`` frame."""
    scale = min(1.0, side / max(width, height))
    return [max(1, round(width * scale)), max(1, round(height * scale))] if scale < 1.0 else [width, height]


def _box(values) -> Optional[list[float]]:
    if values is None or not all(_finite(float(v)) for v in values):
        return None
    return [round(float(v), 1) for v in values]


def _light_levels(seq, log) -> Optional[np.ndarray]:
    """The light on the target per frame (:func:`datasets.light.sequence_levels`, cached), or None
    where it cannot be measured here."""
    from datasets.light import MEASURES, sequence_levels

    try:
        return sequence_levels(seq)[:, MEASURES.index("box")]
    except ToolkitError as exc:
        log(f"{seq.name}: no light panel ({exc})")
        return None


def _sequence_page(source: ReportSource, seq, dataset, prefix: str, files: StagedSite, legend: list,
                   strip: int, scrub: int, log) -> Optional[Page]:
    report, n = source.report, len(seq)
    convention = report.get("convention", "pysot")
    boxes, overlaps = {}, {}
    for run in report["runs"]:
        b = frames.run_boxes(source.results / run, seq.name, n)
        if b is None:
            log(f"{seq.name}: no page (run {run} has no result file for it)")
            return None
        if not frames.scored_as_reported(seq.ground_truth, source.results / run / f"{seq.name}.txt",
                                         report["runs"][run]["per_sequence"][seq.name][SUCCESS.key], convention):
            log(f"{seq.name}: no page (the ground truth or the result file of {run} found here is not what the "
                "report was scored on)")
            return None
        boxes[run] = b
        overlaps[run] = frames.frame_ious(seq.ground_truth, b, convention)
    marked = frames.disagreement_frames(list(overlaps.values()), strip)
    svg_name = f"plots/iou_{file_name(seq.name)}.svg"
    files[prefix + svg_name] = figures.iou_svg(report, overlaps, marked, _light_levels(seq, log)).encode()

    height, width = seq.load_frame(0).shape[:2]
    def night(frame: int, side: int = frames.THUMB_SIDE, stem: str = "f") -> str:
        src = f"img/{file_name(seq.name)}/{stem}{frame:06d}.jpg"
        if prefix + src not in files:
            files[prefix + src], _ = frames.thumbnail(seq.load_frame(frame), side)
        return src

    enhancers: dict[tuple, frames.EnhancedViews] = {}
    for run in report["runs"]:
        enhancer = source.enhancers.get(run)
        if enhancer is not None:
            enhancers.setdefault(enhancer, frames.EnhancedViews(enhancer))

    def overlay(frame: int) -> dict:
        return {"gt": _box(seq.ground_truth[frame]),
                "runs": [_box(boxes[entry["run"]][frame]) for entry in legend]}

    thumbs = []
    for frame in marked:
        views = [{"title": "night frame", "src": night(frame)}]
        for enhancer, views_of in enhancers.items():
            name = enhancer.name
            src = f"img/{file_name(seq.name)}/f{frame:06d}_{file_name(name)}.jpg"
            if prefix + src not in files:
                files[prefix + src] = views_of.thumbnail(dataset.root, seq, frame)
            views.append({"title": "enhanced:", "name": name, "src": src})
        values = {run: float(overlaps[run][frame]) for run in report["runs"]}
        best, worst = max(values, key=values.get), min(values, key=values.get)
        thumbs.append({"frame": frame, "views": views, **overlay(frame),
                       "note": Markup("IoU from %.2f (%s) to %.2f (%s)") % (values[worst], isolated(worst),
                                                                            values[best], isolated(best))})
    scrub_frames = frames.scrub_frames(n, scrub)
    scrubber = {"frames": scrub_frames, "src": [night(f, frames.SCRUB_SIDE, "s") for f in scrub_frames],
                "gt": [_box(seq.ground_truth[f]) for f in scrub_frames],
                "runs": [[_box(boxes[e["run"]][f]) for f in scrub_frames] for e in legend],
                "iou": [[round(float(overlaps[e["run"]][f]), 3) for f in scrub_frames] for e in legend]}
    scores = table("sequence-scores", [("run", "text"), ("success AUC", "number"), ("precision @20 px", "number"),
                                       ("norm. precision @0.20", "number"), ("mean IoU", "number")],
                   [[cell(run), cell(r["per_sequence"][seq.name][SUCCESS.key], heat=True),
                     cell(r["per_sequence"][seq.name][PRECISION.key], heat=True),
                     cell(r["per_sequence"][seq.name].get(NORM_PRECISION.key), heat=True),
                     cell(float(np.nanmean(overlaps[run])) if n else None, heat=True)]
                    for run, r in report["runs"].items()], Markup("Every run on %s") % isolated(seq.name))
    attrs = sorted(a for a, v in seq.attributes.items() if v)
    return Page(f"{prefix}seq/{file_name(seq.name)}.html", "sequence.html",
                {"sequence": seq.name, "frames": n, "attributes_of": attrs, "size": [width, height],
                 "tsize": _fit(width, height, frames.THUMB_SIDE), "ssize": _fit(width, height, frames.SCRUB_SIDE),
                 "iou_src": svg_name, "thumbs": thumbs, "scrubber": scrubber, "legend": legend, "scores": scores})


def build_compare_page(source: CompareSource, prefix: str, files: StagedSite, nav: list) -> Page:
    result = source.result
    files[prefix + "forest.svg"] = figures.forest_svg(result).encode()
    with_reference = result.get("reference") is not None
    columns = [("reports", "text"), ("run", "text"), ("baseline", "text"), ("sequences", "number"),
               ("baseline mean", "number"), ("mean", "number"), ("gain [95 % interval]", "number"),
               ("better", "number"), ("worse", "number")]
    if with_reference:
        columns += [("reference mean", "number"), ("reference gain [95 % interval]", "number"),
                    ("minus reference [95 % interval]", "number"), ("share of reference gain", "number"),
                    ("share 95 % interval", "text")]
    rows = []
    for r in result["rows"]:
        row = [cell(r["reports"]), cell(r["run"]), cell(r["baseline"]), cell(r["sequences"], "int"),
               cell(r["baseline_mean"]), cell(r["mean"]), cell(r["gain"], "gain", interval=r.get("gain_ci95")),
               cell(r["sequences_better"], "int"), cell(r["sequences_worse"], "int")]
        if with_reference:
            interval = r.get("share_ci95")
            row += [cell(r.get("reference_mean")),
                    cell(r.get("reference_gain"), "gain", interval=r.get("reference_gain_ci95")),
                    cell(r.get("minus_reference"), "gain", interval=r.get("minus_reference_ci95")),
                    cell(r.get("share_of_reference_gain"), "share"),
                    cell(f"[{100 * interval[0]:.0f} %, {100 * interval[1]:.0f} %]" if interval else
                         "– (the reference's gain is not clearly above 0)" if r.get("share_of_reference_gain") is not None
                         else "–")]
        rows.append(row)
    return Page(prefix + "index.html", "compare.html",
                {"result": result, "label": source.label, "source_path": str(source.path), "nav": nav,
                 "table": table("compare", columns, rows,
                                Markup("%s, paired over sequences (%s, %d resamples)")
                                % (result["metric"], isolated(result["method"]), result["resamples"]))})


# -- writing -----------------------------------------------------------------------------------------
def _environment():
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(PACKAGE / "templates")),
                             autoescape=jinja2.select_autoescape(["html"]), undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["bdi"] = isolated
    env.filters["isolated"] = isolated_text
    return env


def build_site(reports: list[ReportSource], compares: list[CompareSource], out: Path,
               strip: int = STRIP_FRAMES, scrub: int = SCRUB_FRAMES, log: Callable[[str], None] = print,
               attribute_plots: int = ATTRIBUTE_PLOTS) -> Path:
    """Write the site to ``out`` (replacing a previous one whole) and return its ``index.html``."""
    if not reports and not compares:
        raise ToolkitError("nothing to report: give a report.json or a compare.json")
    out = Path(out).absolute()
    for s in reports:  # every name checked before anything is written, the lock file included
        check_names(s.report, s.path)
        s.enhancers = {run: _run_enhancer(s, run) for run in s.report["runs"]} if s.results else {}
    check_target(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with ExclusiveLock(out.parent / f".{out.name}.lock", "another `toolkit report` is building this site "
                                                          f"(it holds .{out.name}.lock beside it); wait for it "
                                                          "to finish, or use another --out", out):
        with StagedSite(out) as files:
            index = _build_site(reports, compares, files, strip, scrub, log, attribute_plots)
            files.commit()
            return index


def _build_site(reports: list[ReportSource], compares: list[CompareSource], files: StagedSite, strip: int,
                scrub: int, log: Callable[[str], None], attribute_plots: int) -> Path:
    start = time.perf_counter()
    entries = [("report", s) for s in reports] + [("compare", s) for s in compares]
    prefixes = {}
    for i, (kind, s) in enumerate(entries):
        prefixes[id(s)] = "" if i == 0 else (f"r-{s.label}/" if kind == "report" else f"compare-{s.label}/")
    nav = [{"label": s.label if kind == "report" else f"compare: {s.label}", "href": prefixes[id(s)] + "index.html",
            "prefix": prefixes[id(s)]} for kind, s in entries]
    pages: list[Page] = []
    for kind, s in entries:
        if kind == "report":
            log(f"site: report {s.path} ({len(s.report['runs'])} runs)")
            pages += build_report_pages(s, prefixes[id(s)], files, nav, strip, scrub, log, attribute_plots)
        else:
            pages.append(build_compare_page(s, prefixes[id(s)], files, nav))
    env = _environment()
    for page in pages:
        depth = page.path.count("/")
        root = "../" * depth
        section = page.path.split("/")[0] + "/" if page.path.startswith(("r-", "compare-")) else ""
        html = env.get_template(page.template).render(root=root, base=root + section, section=section,
                                                      generated=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                                      **page.context)
        files[page.path] = html.encode()
    for name in ("site.css", "site.js"):
        files[f"static/{name}"] = (PACKAGE / "static" / name).read_bytes()
    index = files.out / "index.html"
    log(f"site: {len(pages)} pages, {len(files)} files, {files.size / 1e6:.1f} MB in "
        f"{time.perf_counter() - start:.1f} s: {index}")
    return index
