"""Success and precision plots (pysot style) and gain bar charts from a report, PNG and PDF, headless.

Legends read ``[0.xxx] run`` sorted by score, as pysot's plots do; all runs of one tracker share its
colour and each enhancer has its own line style, so the effect of an enhancer reads at a glance.
Attribute names come from dataset files: in a file name their separators and control characters
become ``_`` (the title keeps the name as written), so every plot lands in the output folder.
"""

from __future__ import annotations

import hashlib
import io
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toolkit.core.io import atomic_write_bytes, safe_component  # noqa: E402

LINE_STYLES = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1))]


def _styles(report: dict) -> dict[str, tuple]:
    trackers = sorted({r["tracker"] for r in report["runs"].values()})
    enhancers = sorted({r["enhancer"] or "" for r in report["runs"].values()}, key=lambda e: (e != "identity", e))
    colours = plt.get_cmap("tab10")
    return {name: (colours(trackers.index(r["tracker"]) % 10), LINE_STYLES[enhancers.index(r["enhancer"] or "") % len(LINE_STYLES)])
            for name, r in report["runs"].items()}


def _save(fig, stem: Path) -> list[Path]:
    paths = []
    for ext in ("png", "pdf"):
        buffer = io.BytesIO()
        fig.savefig(buffer, format=ext, dpi=150, bbox_inches="tight")
        # appended, not with_suffix: that would cut an attribute name at its last dot ("A.B" → "A.png")
        path = stem.parent / safe_component(f"{stem.name}.{ext}", "plot file")
        atomic_write_bytes(path, buffer.getvalue())
        paths.append(path)
    plt.close(fig)
    return paths


_UNSAFE = re.compile(r"[/\\\x00-\x1f\x7f]")


def file_stems(groups: list[str]) -> dict[str, str]:
    """Each group name as a file-name part: unsafe characters → ``_``, overlong names shortened with a
    digest, and a ``_2``, ``_3`` … where two names would meet in one file."""
    stems, used = {}, set()
    for group in groups:
        stem = _UNSAFE.sub("_", group)
        if len(stem.encode()) > 120:
            stem = stem.encode()[:100].decode(errors="ignore") + "-" + hashlib.sha256(group.encode()).hexdigest()[:8]
        candidate, k = stem, 1
        while candidate in used:
            k += 1
            candidate = f"{stem}_{k}"
        used.add(candidate)
        stems[group] = candidate
    return stems


def _metric(report: dict, run: str, group: str) -> dict:
    r = report["runs"][run]
    return r["overall"] if group == "ALL" else r["attributes"][group]


def curve_plot(report: dict, group: str, kind: str, stem: Path) -> list[Path]:
    """:func:`curve_figure` as PNG and PDF."""
    return _save(curve_figure(report, group, kind), stem)


def curve_figure(report: dict, group: str, kind: str, size: tuple[float, float] = (6, 4.5), legend_size: int = 8):
    """pysot's success (``kind="success"``) or precision plot of one attribute group (``ALL``: every
    sequence), runs sorted by score, each ``[score] name``: the one figure ``toolkit plot`` saves and
    the results site draws as SVG."""
    styles = _styles(report)
    dataset = report["dataset"]["name"]
    if kind == "success":
        x, key, score, xlabel, title = (np.linspace(0, 1, 21), "success_curve", "success_auc", "Overlap threshold",
                                        "Success plots of OPE")
    else:
        x, key, score, xlabel, title = (np.arange(51), "precision_curve", "precision_20px",
                                        "Location error threshold (px)", "Precision plots of OPE")
    runs = [r for r in report["runs"] if group == "ALL" or group in report["runs"][r]["attributes"]]
    runs.sort(key=lambda r: -_metric(report, r, group)[score])
    fig, ax = plt.subplots(figsize=size)
    for run in runs:
        m = _metric(report, run, group)
        colour, style = styles[run]
        ax.plot(x[:len(m[key])], m[key], color=colour, linestyle=style, linewidth=2, label=f"[{m[score]:.3f}] {run}")
    count = report["dataset"]["sequences"] if group == "ALL" else report.get("attribute_sequences", {}).get(group, 0)
    ax.set_title(f"{title} on {dataset} — {group} ({count} sequences)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("Success rate" if kind == "success" else "Precision")
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(0, 1)
    ax.grid(True, alpha=0.4)
    ax.legend(loc="lower left" if kind == "success" else "lower right", fontsize=legend_size)
    return fig


def gain_chart(report: dict, stem: Path) -> list[Path]:
    rows = [g for g in report["gains"] if g["subset"] == "ALL"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    labels = [f"{g['tracker']}\n+{g['enhancer']}" for g in rows]
    for ax, key, title in ((axes[0], "success_gain_pct", "Success gain (%)"),
                           (axes[1], "precision_gain_pct", "Precision gain (%)")):
        values = [g[key] if g[key] is not None else 0.0 for g in rows]
        colours = ["tab:green" if v >= 0 else "tab:red" for v in values]
        ax.bar(range(len(values)), values, color=colours)
        ax.axhline(0, color="black", linewidth=0.8)
        ax.set_xticks(range(len(values)), labels, fontsize=7)
        ax.set_title(title)
        ax.grid(True, axis="y", alpha=0.4)
    if not rows:
        axes[0].text(0.5, 0.5, "no enhancer runs with a baseline", ha="center", transform=axes[0].transAxes)
    fig.suptitle(f"Gain over each tracker's baseline on {report['dataset']['name']}")
    return _save(fig, stem)


def plot_report(report: dict, out: Path) -> list[Path]:
    """All plots of a report: success and precision overall and per attribute, and the gain chart."""
    out = Path(out)
    paths = []
    groups = ["ALL"] + sorted(report.get("attribute_sequences", {}))
    stems = file_stems(groups)
    for group in groups:
        for kind in ("success", "precision"):
            paths += curve_plot(report, group, kind, out / f"{kind}_{stems[group]}")
    paths += gain_chart(report, out / "gains")
    if report.get("by_light"):
        paths += light_gain_chart(report, out / "gain_by_light") + light_score_chart(report, out / "success_by_light")
    return paths


def _light_axis(ax, report: dict) -> list[str]:
    bins = report["by_light"]["subsets"]
    counts = report["frame_attribute_frames"]
    ax.set_xticks(range(len(bins)), [f"{b.removeprefix('light ')}\n({counts[b]} fr.)" for b in bins], fontsize=7)
    ax.set_xlabel(f"light on the target ({report['by_light']['measure']} luma, 0-255)")
    ax.grid(True, alpha=0.4)
    return bins


def light_gain_chart(report: dict, stem: Path, weighting: str = "frames") -> list[Path]:
    """:func:`light_gain_figure` as PNG and PDF."""
    return _save(light_gain_figure(report, weighting), stem)


def light_gain_figure(report: dict, weighting: str = "frames"):
    """Each enhancer's gain over its tracker's baseline per light bin, with the 95 % interval as a band
    (frames pooled by default; ``weighting="sequences"`` for the per-sequence weighted scores): one
    row per tracker (success gain, precision gain), one colour per enhancer, the legend beside its
    row; the one figure the plots and the results site draw."""
    rows_of = {}
    for g in report["frame_gains"]:
        if g["weighting"] == weighting:
            rows_of.setdefault(g["tracker"], {}).setdefault(g["enhancer"], {})[g["subset"]] = g
    trackers = list(rows_of) or ["(no gains)"]
    enhancers = list(dict.fromkeys(e for per in rows_of.values() for e in per))
    palette = plt.get_cmap("tab10")
    colours = {e: palette(k % 10) for k, e in enumerate(enhancers)}
    fig, axes = plt.subplots(len(trackers), 2, figsize=(11, 0.6 + 2.6 * len(trackers)), squeeze=False, sharex=True)
    for row, tracker in enumerate(trackers):
        for ax, short, title in ((axes[row, 0], "success", "success AUC gain"),
                                 (axes[row, 1], "precision", "precision@20px gain")):
            bins = _light_axis(ax, report)
            for enhancer, by_bin in rows_of.get(tracker, {}).items():
                x = [k for k, b in enumerate(bins) if by_bin.get(b, {}).get(f"{short}_gain") is not None]
                if not x:
                    continue
                gain = [by_bin[bins[k]][f"{short}_gain"] for k in x]
                intervals = [by_bin[bins[k]][f"{short}_gain_ci95"] or (g, g) for k, g in zip(x, gain)]
                ax.plot(x, gain, color=colours[enhancer], marker="o", markersize=3, label=enhancer)
                ax.fill_between(x, [i[0] for i in intervals], [i[1] for i in intervals], color=colours[enhancer],
                                alpha=0.15)
            ax.axhline(0, color="black", linewidth=0.8)
            ax.set_title(f"{tracker}: {title}", fontsize=9)
            if row < len(trackers) - 1:
                ax.set_xlabel("")
        if rows_of.get(tracker):
            axes[row, 1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.suptitle(f"Gain over each tracker alone by the light on the target on {report['dataset']['name']} "
                 f"({'frames pooled' if weighting == 'frames' else 'per-sequence weighted'}; bands: 95 % over sequences)",
                 fontsize=9)
    fig.tight_layout()
    return fig


def light_score_chart(report: dict, stem: Path, weighting: str = "frames") -> list[Path]:
    """:func:`light_score_figure` as PNG and PDF."""
    return _save(light_score_figure(report, weighting), stem)


def light_score_figure(report: dict, weighting: str = "frames"):
    """Success AUC of every run per light bin."""
    styles = _styles(report)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    bins = _light_axis(ax, report)
    for run, entry in report["runs"].items():
        scores = [entry["frame_attributes"][b] if weighting == "sequences" else entry["frame_attributes"][b]["pooled"]
                  for b in bins]
        x = [k for k, v in enumerate(scores) if v["success_auc"] is not None]
        colour, style = styles[run]
        ax.plot(x, [scores[k]["success_auc"] for k in x], color=colour, linestyle=style, marker="o", markersize=3,
                label=run)
    ax.set_ylim(0, 1)
    ax.set_ylabel("Success AUC")
    ax.set_title(f"Success by the light on the target on {report['dataset']['name']}", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    return fig


def comparison_chart(result: dict, stem: Path) -> list[Path]:
    """The forest plot of a ``toolkit compare`` result (:func:`comparison_figure`) as PNG and PDF."""
    return _save(comparison_figure(result), stem)


def comparison_figure(result: dict):
    """A forest plot of a ``toolkit compare`` result: per run, each report's gain over the baseline
    and the pooled one as points with their 95 % intervals; with a reference, its gain beside them
    (hollow), so "how much of the reference's gain" reads off each line. The caller saves it."""
    rows = result["rows"]
    runs = list(dict.fromkeys(r["run"] for r in rows))
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 0.45 * len(rows) / len(runs) + 1.6),
                             sharey=True, squeeze=False)
    for ax, run in zip(axes[0], runs):
        mine = [r for r in rows if r["run"] == run]
        ys = np.arange(len(mine))[::-1].astype(float)
        for y, row in zip(ys, mine):
            pooled = row["reports"] == "POOLED"
            if row.get("reference") is not None:
                low, high = row["reference_gain_ci95"] or (row["reference_gain"],) * 2
                ax.errorbar(row["reference_gain"], y - 0.18, xerr=[[row["reference_gain"] - low], [high - row["reference_gain"]]],
                            fmt="o", mfc="white", color="tab:grey", capsize=2, markersize=5)
            low, high = row["gain_ci95"] or (row["gain"],) * 2
            ax.errorbar(row["gain"], y + 0.18 if row.get("reference") is not None else y,
                        xerr=[[row["gain"] - low], [high - row["gain"]]], fmt="D" if pooled else "o",
                        color="tab:blue", capsize=2, markersize=6 if pooled else 5)
        ax.axvline(0, color="black", linewidth=0.8)
        ax.set_yticks(ys, [f"{r['reports']} ({r['sequences']})" for r in mine], fontsize=8)
        ax.set_title(run, fontsize=10)
        ax.set_xlabel(f"{result['metric']} gain over the baseline")
        ax.grid(True, axis="x", alpha=0.4)
    if result.get("reference"):
        axes[0][0].plot([], [], "o", color="tab:blue", label="run")
        axes[0][0].plot([], [], "o", mfc="white", color="tab:grey", label=result["reference"])
        axes[0][0].legend(fontsize=8, loc="best")
    fig.suptitle("Paired gains with 95 % intervals (bootstrap over sequences)", fontsize=10)
    return fig
