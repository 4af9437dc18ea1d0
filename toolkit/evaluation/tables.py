"""Tables from a report, in the DarkLighter paper's form, as Markdown, CSV and LaTeX (pandas).

- ``scores``: every run — success AUC, precision@20 px, normalised precision, speed.
- ``gains`` (paper Table I): per run, success/precision, absolute and % gain over the baseline with its
  95 % interval over sequences (paired bootstrap), and
  on day/night twins the fraction of the day→night gap it recovers.
- ``attributes`` (paper Table II): per attribute, success/precision without and with each enhancer, Δ%.
- ``sequences``: per sequence and run, the scores, FPS and the enhancer's and tracker's milliseconds.
- ``repeats`` (when runs were repeated): per configuration, each score's mean, spread and range.
- ``attribute_scores``: runs × attributes, one score (success AUC by default) per cell, the numbers
  of the per-attribute radar (``toolkit plot`` writes it beside the plots).
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from toolkit.core.io import atomic_write_text
from toolkit.evaluation.per_sequence import sequences_table
from toolkit.evaluation.metrics import METRIC_KEYS, NORM_PRECISION, PRECISION, SUCCESS, TIMING_KEYS


def scores_table(report: dict) -> pd.DataFrame:
    rows = []
    for name, run in report["runs"].items():
        o = run["overall"]
        rows.append({"run": name, "tracker": run["tracker"], "enhancer": run["enhancer"] or "",
                     **{key: o[key] for key in METRIC_KEYS + TIMING_KEYS}})
    return pd.DataFrame(rows).sort_values(SUCCESS.key, ascending=False, kind="stable").reset_index(drop=True)


def gains_table(report: dict, subset: str = "ALL") -> pd.DataFrame:
    rows = []
    for g in report["gains"]:
        if g["subset"] != subset:
            continue
        rows.append({"run": g["run"], "tracker": g["tracker"], "enhancer": g["enhancer"], "baseline": g["baseline"],
                     "success": g[SUCCESS.key], "success_gain": g[SUCCESS.key] - g["baseline_success_auc"],
                     "success_gain_pct": g["success_gain_pct"],
                     "precision": g[PRECISION.key],
                     "precision_gain": g[PRECISION.key] - g["baseline_precision_20px"],
                     "precision_gain_pct": g["precision_gain_pct"],
                     **_interval("success_gain", g.get("success_gain_ci95")),
                     **_interval("precision_gain", g.get("precision_gain_ci95")),
                     "gap_recovered_success": g.get("gap_recovered_success"),
                     "gap_recovered_precision": g.get("gap_recovered_precision")})
    columns = ["run", "tracker", "enhancer", "baseline", "success", "success_gain", "success_gain_pct",
               "precision", "precision_gain", "precision_gain_pct"]
    if any("success_gain_ci95" in g for g in report["gains"]):
        columns[7:7] = ["success_gain_ci95_low", "success_gain_ci95_high"]
        columns += ["precision_gain_ci95_low", "precision_gain_ci95_high"]
    if any("gap_recovered_success" in g for g in report["gains"]):
        columns += ["gap_recovered_success", "gap_recovered_precision"]
    return pd.DataFrame(rows, columns=columns)


def _interval(name: str, interval) -> dict:
    low, high = interval if interval else (None, None)
    return {f"{name}_ci95_low": low, f"{name}_ci95_high": high}


def attributes_table(report: dict) -> pd.DataFrame:
    rows = []
    for g in report["gains"]:
        if g["subset"] == "ALL":
            continue
        rows.append({"attribute": g["subset"], "run": g["run"], "tracker": g["tracker"], "enhancer": g["enhancer"],
                     "success_without": g["baseline_success_auc"], "success_with": g[SUCCESS.key],
                     "success_delta_pct": g["success_gain_pct"],
                     "precision_without": g["baseline_precision_20px"], "precision_with": g[PRECISION.key],
                     "precision_delta_pct": g["precision_gain_pct"]})
    columns = ["attribute", "run", "tracker", "enhancer", "success_without", "success_with", "success_delta_pct",
               "precision_without", "precision_with", "precision_delta_pct"]
    return pd.DataFrame(rows, columns=columns)


def attribute_scores_table(report: dict, metric: str = SUCCESS.key) -> pd.DataFrame:
    """One row per run (best overall ``metric`` first), one column per subset: ``ALL`` then each attribute,
    headed with its number of sequences (``FM (5)``); a run scored without an attribute gets NaN there."""
    counts = {"ALL": report["dataset"]["sequences"], **dict(sorted(report.get("attribute_sequences", {}).items()))}
    rows = []
    for name, run in report["runs"].items():
        row = {"run": name}
        for group, count in counts.items():
            scores = run["overall"] if group == "ALL" else run["attributes"].get(group)
            row[f"{group} ({count})"] = scores[metric] if scores else math.nan
        rows.append(row)
    frame = pd.DataFrame(rows, columns=["run", *(f"{g} ({n})" for g, n in counts.items())])
    return frame.sort_values(f"ALL ({counts['ALL']})", ascending=False, kind="stable").reset_index(drop=True)


def markdown_table(headers: list[str], rows: list[list[str]]) -> str:
    """A GitHub Markdown table of already formatted cells (no `tabulate` dependency)."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in rows]
    return "\n".join(lines) + "\n"


def _cell(col: str, value) -> str:
    """One value as the tables write it: 3 decimals for scores, signed for gains, 2 for % columns."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, float):
        return (f"{value:+.2f}" if col.endswith("_pct") else
                f"{value:+.3f}" if col.endswith(("_gain", "_ci95_low", "_ci95_high")) else
                f"{value:.1f}" if col in ("fps", "enhancer_ms", "tracker_ms") else f"{value:.3f}")
    return str(value)


def to_markdown(frame: pd.DataFrame) -> str:
    """``frame`` as Markdown: 3 decimals for scores, 2 with sign for % columns."""
    headers = list(frame.columns)
    rows = [[_cell(col, row[col]) for col in headers] for _, row in frame.iterrows()]
    return markdown_table(headers, rows)


#: what the terminal gets of each table (the files keep every column): (header, its columns; two
#: columns are an interval, printed "[low, high]")
TERMINAL_COLUMNS = {
    "scores": [("success", [SUCCESS.key]), ("precision", [PRECISION.key]), ("norm.prec", [NORM_PRECISION.key]),
               ("fps", ["fps"]), ("enh ms", ["enhancer_ms"]), ("trk ms", ["tracker_ms"])],
    "gains": [("success", ["success"]), ("gain", ["success_gain"]), ("95 % interval", ["success_gain_ci95_low",
                                                                                      "success_gain_ci95_high"]),
              ("prec. gain", ["precision_gain"]), ("gap rec.", ["gap_recovered_success"])],
    # the frame-wise gains (``eval --by light``): one row per subset (light bin), weighting and run
    "frame_gains": [("weighting", ["weighting"]), ("frames", ["frames"]), ("success", ["success"]),
                    ("gain", ["success_gain"]), ("95 % interval", ["success_gain_ci95_low", "success_gain_ci95_high"]),
                    ("prec. gain", ["precision_gain"])],
}
TERMINAL_WIDTH = 100


def to_terminal(frame: pd.DataFrame, table: str) -> str:
    """A compact, aligned text table of ``frame`` (a ``scores``, ``gains`` or ``frame_gains`` table)
    that fits :data:`TERMINAL_WIDTH` columns: the run (with its subset, for frame-wise gains), then
    :data:`TERMINAL_COLUMNS` of what it has; long labels are shortened with an ellipsis."""
    present = [(header, cols) for header, cols in TERMINAL_COLUMNS[table] if all(c in frame.columns for c in cols)]
    rows = []
    for _, row in frame.iterrows():
        cells = []
        for _, cols in present:
            values = [_cell(c, row[c]) for c in cols]
            cells.append(f"[{values[0]}, {values[1]}]" if len(cols) == 2 else values[0])
        label = str(row["run"]) if "run" in frame.columns else f"{row['tracker']}_{row['enhancer']} {row['subset']}"
        rows.append([label, *cells])
    headers = ["run", *(header for header, _ in present)]
    widths = [max(len(r[i]) for r in [headers, *rows]) for i in range(len(headers))]
    room = TERMINAL_WIDTH - sum(widths[1:]) - 2 * (len(widths) - 1)
    widths[0] = max(8, min(widths[0], room))

    def line(cells):
        first = cells[0] if len(cells[0]) <= widths[0] else cells[0][:widths[0] - 1] + "…"
        return "  ".join([first.ljust(widths[0]), *(c.rjust(w) for c, w in zip(cells[1:], widths[1:]))]).rstrip()

    return "\n".join([line(headers), *(line(r) for r in rows)]) + "\n"


#: below this many sequences a bootstrap interval over sequences undercovers: said beside it
FEW_SEQUENCES = 10


def interval_caveat(sequences: int) -> str:
    """The line printed under intervals resampled from fewer than :data:`FEW_SEQUENCES` sequences ("" else)."""
    if sequences >= FEW_SEQUENCES:
        return ""
    return (f"caveat: the 95 % intervals resample {sequences} sequences; with fewer than {FEW_SEQUENCES} a "
            "bootstrap interval is too narrow (it undercovers), read it as a rough guide")


def definitions_note(report: dict) -> str:
    """The lines under every Markdown table: the convention its numbers were scored with and how each
    score is defined (the report's ``metrics``; for an older report, its convention's)."""
    from toolkit.evaluation.conventions import metric_definitions

    metrics = metric_definitions(report)
    lines = [f"Scored with the {metrics['convention']} convention."]
    lines += [f"- {key}: {text}" for key, text in metrics.items() if key != "convention"]
    return "\n" + "\n".join(lines) + "\n"


def write_tables(report: dict, out: Path) -> dict[str, pd.DataFrame]:
    """Write scores/gains/attributes/sequences as .md, .csv and .tex under ``out``; return the frames."""
    tables = {"scores": scores_table(report), "gains": gains_table(report), "attributes": attributes_table(report),
              "sequences": sequences_table(report)}
    if report.get("repeats"):
        from toolkit.evaluation.repeats import repeats_table

        tables["repeats"] = repeats_table(report)
    notes = definitions_note(report)
    for name, frame in tables.items():
        atomic_write_text(out / f"{name}.md", to_markdown(frame) + notes)
        atomic_write_text(out / f"{name}.csv", frame.to_csv(index=False, float_format="%.6f"))
        atomic_write_text(out / f"{name}.tex", frame.to_latex(index=False, float_format="%.3f", na_rep="--"))
    return tables
