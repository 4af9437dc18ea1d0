"""The site's figures as SVG text (matplotlib's SVG backend): success/precision curves, IoU over
frames, and the forest plot of a ``toolkit compare`` result.

Colours and line styles are :mod:`toolkit.plots`' (one colour per tracker, one dash per enhancer),
so a run looks the same in the PNG plots, in these figures and in the boxes drawn on the frames.
The SVG is made reproducible (fixed id salt, no date), so rebuilding a site changes no figure
whose data did not change.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toolkit.plots import _styles, comparison_figure  # noqa: E402

_RC = {"svg.hashsalt": "toolkit-report", "svg.fonttype": "path", "font.size": 9}


def run_styles(report: dict) -> dict[str, tuple]:
    """Per run: (matplotlib colour, matplotlib line style, CSS colour, SVG dash array)."""
    out = {}
    for run, (colour, style) in _styles(report).items():
        css = matplotlib.colors.to_hex(colour)
        out[run] = (colour, style, css, _dasharray(style))
    return out


def _dasharray(style) -> str:
    """The SVG ``stroke-dasharray`` of a matplotlib line style, in units of the line width."""
    named = {"-": "", "--": "6 3", "-.": "6 2 2 2", ":": "2 2"}
    if isinstance(style, str):
        return named.get(style, "")
    _, pattern = style
    return " ".join(str(v * 1.5) for v in pattern)


def _svg(fig) -> str:
    buffer = io.StringIO()
    fig.savefig(buffer, format="svg", bbox_inches="tight", metadata={"Date": None})
    plt.close(fig)
    return buffer.getvalue()


def _metric(report: dict, run: str, group: str) -> dict:
    r = report["runs"][run]
    return r["overall"] if group == "ALL" else r["attributes"][group]


def curve_svg(report: dict, group: str, kind: str) -> str:
    """pysot's success (``kind="success"``) or precision plot of one attribute group (``ALL``: every sequence)."""
    styles = run_styles(report)
    if kind == "success":
        x, key, score, xlabel, title = np.linspace(0, 1, 21), "success_curve", "success_auc", "Overlap threshold", "Success"
    else:
        x, key, score, xlabel, title = np.arange(51), "precision_curve", "precision_20px", "Location error threshold (px)", "Precision"
    runs = [r for r in report["runs"] if group == "ALL" or group in report["runs"][r]["attributes"]]
    runs.sort(key=lambda r: -_metric(report, r, group)[score])
    with plt.rc_context(_RC):
        fig, ax = plt.subplots(figsize=(5.2, 3.9))
        for run in runs:
            m = _metric(report, run, group)
            colour, style, _, _ = styles[run]
            ax.plot(x[:len(m[key])], m[key], color=colour, linestyle=style, linewidth=1.8,
                    label=f"[{m[score]:.3f}] {run}")
        count = report["dataset"]["sequences"] if group == "ALL" else report.get("attribute_sequences", {}).get(group, 0)
        ax.set_title(f"{title} plot of OPE — {group} ({count} sequences)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("Success rate" if kind == "success" else "Precision")
        ax.set_xlim(x[0], x[-1])
        ax.set_ylim(0, 1)
        ax.grid(True, alpha=0.4)
        ax.legend(loc="lower left" if kind == "success" else "lower right", fontsize=7)
        return _svg(fig)


def iou_svg(report: dict, overlaps: dict[str, np.ndarray], marked: list[int]) -> str:
    """IoU of every run over the frames, one panel per tracker (its enhancers as line styles);
    ``marked`` frames (those the thumbnail strip shows) get a vertical line."""
    styles = run_styles(report)
    trackers = list(dict.fromkeys(report["runs"][r]["tracker"] for r in overlaps))
    with plt.rc_context(_RC):
        fig, axes = plt.subplots(len(trackers), 1, figsize=(8, 1.25 + 1.35 * len(trackers)), sharex=True,
                                 squeeze=False)
        for ax, tracker in zip(axes[:, 0], trackers):
            for run, iou in overlaps.items():
                if report["runs"][run]["tracker"] != tracker:
                    continue
                colour, style, _, _ = styles[run]
                ax.plot(np.arange(len(iou)), np.nan_to_num(iou, nan=0.0), color=colour, linestyle=style,
                        linewidth=1.3, label=run)
            for frame in marked:
                ax.axvline(frame, color="0.55", linewidth=0.8, linestyle=":")
            ax.set_ylim(-0.02, 1.02)
            ax.set_ylabel("IoU")
            ax.grid(True, alpha=0.35)
            ax.legend(loc="upper right", fontsize=7, ncol=min(4, len(overlaps)), framealpha=0.8)
        axes[-1, 0].set_xlabel("frame")
        axes[-1, 0].set_xlim(0, max(len(v) for v in overlaps.values()) - 1)
        fig.suptitle("IoU with the ground truth over the frames (dotted: the frames shown below)", fontsize=9)
        return _svg(fig)


def forest_svg(result: dict) -> str:
    """The forest plot of a ``toolkit compare`` result (the one ``toolkit compare --out`` draws) as SVG."""
    with plt.rc_context(_RC):
        return _svg(comparison_figure(result))
