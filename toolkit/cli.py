"""The ``toolkit`` command line: list plug-ins, run OPE, and (in later modules) evaluate and plot.

Every user error surfaces as one line, ``toolkit: error: <file>:<line>: <what>``, and exit code 2;
``TOOLKIT_DEBUG=1`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Optional

from toolkit.errors import ToolkitError

DEFAULT_DATASET = "synthdark"
DEFAULT_RESULTS = Path("runs")


def _csv(value: str) -> list[str]:
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return items


def _size(value: str) -> tuple[int, int]:
    parts = value.lower().replace(",", "x").split("x")
    try:
        height, width = (int(parts[0]), int(parts[-1])) if len(parts) in (1, 2) else (0, 0)
    except ValueError:
        height = width = 0
    if height < 1 or width < 1:
        raise argparse.ArgumentTypeError(f"expected HxW or N with positive integers, got {value!r}")
    return height, width


def _float_pair(value: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO,HI (two numbers), got {value!r}") from None
    return low, high


def _positive_floats(value: str) -> tuple[float, ...]:
    try:
        numbers = tuple(float(v) for v in value.split(",") if v.strip())
    except ValueError:
        numbers = ()
    if not numbers or not all(math.isfinite(n) and n > 0 for n in numbers):
        raise argparse.ArgumentTypeError(f"expected positive numbers separated by commas, got {value!r}")
    return numbers


def _map_size(value: str) -> int:
    try:
        size = int(value)
    except ValueError:
        size = -1
    if size < 0:
        raise argparse.ArgumentTypeError(f"expected a size in pixels >= 0 (0 = full resolution), got {value!r}")
    return size


MAP_SIZE_TRACKING_HELP = ("learned enhancers (darklighter, zerodce: their maps; enlightengan: its residual): "
                          "run the network on a copy whose long side is N px when the image is larger, and "
                          "upsample; 0 = full resolution, as the authors' code (default: the enhancer's tracking "
                          "size, 320 px, see `toolkit list`)")


def _formatter(prog):
    return argparse.RawDescriptionHelpFormatter(prog, max_help_position=32)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="toolkit",
        formatter_class=_formatter,
        description="Benchmark visual object trackers in the dark, with and without low-light enhancers.",
        epilog="examples:\n"
               "  toolkit list\n"
               "  toolkit run --tracker csrt,kcf --enhancer identity\n"
               "  toolkit run --tracker csrt --enhancer identity --dataset uavdark135 --root ~/data/UAVDark135\n"
               "  toolkit demo",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("list", help="list registered trackers, enhancers and datasets", formatter_class=_formatter)
    p.add_argument("kind", nargs="?", choices=["trackers", "enhancers", "datasets"], help="only this kind")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("run", formatter_class=_formatter,
                       help="run trackers × enhancers on a dataset (one-pass evaluation protocol)",
                       description="Run every tracker × enhancer combination on every sequence. Results go to "
                                   "RESULTS/<dataset>/<tracker>_<enhancer>/<seq>.txt (x,y,w,h per frame) and "
                                   "<seq>_time.txt (enhancer and tracker seconds per frame). Finished sequences "
                                   "are skipped when a run is repeated; --force re-runs them.")
    add_run_arguments(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("eval", formatter_class=_formatter,
                       help="score run folders against ground truth (success AUC, precision, gains)",
                       description="Evaluate every run folder in RUNS_DIR (each holding <seq>.txt) against the "
                                   "dataset's ground truth (only anno/ is read, no images). Writes report.json and "
                                   "the tables (scores, gains, attributes as .md/.csv/.tex) to --out.")
    p.add_argument("--dataset", default=DEFAULT_DATASET, help="dataset name (default: %(default)s)")
    p.add_argument("--root", type=Path, help="dataset root (ground truth under anno/)")
    p.add_argument("--dataset-seed", type=int, metavar="N",
                   help="generated datasets (synthdark, synthdark_day): the scenes of seed N, rendered into "
                        "their own cache folder (default: the seed a --root records, else 0)")
    p.add_argument("--results", type=Path, metavar="RUNS_DIR",
                   help="folder of run folders (default: runs/<dataset>)")
    p.add_argument("--runs", type=_csv, metavar="a,b", help="only these run folders")
    p.add_argument("--sequences", type=_csv, metavar="a,b", help="only these sequences")
    p.add_argument("--convention", default="pysot", choices=["pysot", "pytracking", "pytracking_wh", "got10k"],
                   help="metric convention (default: pysot, which UAV papers use); pytracking: current "
                        "pytracking, a ground-truth frame is valid when x, y, w and h are all > 0; "
                        "pytracking_wh: the pytracking copy bundled with the SCT/UDAT code, valid when w, h > 0")
    p.add_argument("--out", type=Path, help="output folder (default: RUNS_DIR)")
    p.add_argument("--baseline", metavar="RUN", help="compare every run with this one (default: the tracker's identity run)")
    p.add_argument("--allow-length-mismatch", action="store_true",
                   help="pad short results with NaN and truncate long ones (recorded in report.json)")
    p.add_argument("--check", type=Path, metavar="EXPECTED.json",
                   help="exit 1, listing each metric that moved beyond --tol from this stored report")
    p.add_argument("--day-report", type=Path, metavar="DAY_REPORT.json",
                   help="report.json of the same trackers on the day twins: adds gap_recovered, the share of "
                        "the day-to-night gap each enhancer recovers")
    p.add_argument("--no-curves", action="store_true",
                   help="--check compares scores only, not the per-threshold curves")
    p.add_argument("--tol", type=float, default=1e-9, help="absolute tolerance for --check (default: %(default)g)")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("compare", formatter_class=_formatter,
                       help="paired comparison of runs pooled over several reports, with 95 %% intervals",
                       description="Pair each run with a baseline (default: its tracker's identity run) and, with "
                                   "--reference, with a reference run, sequence by sequence, in each report.json "
                                   "written by `toolkit eval`, and pooled over all of them (every sequence weighs "
                                   "the same). Prints the mean, the gain over the baseline, the difference to the "
                                   "reference and the share of the reference's gain, each with a 95 % interval "
                                   "(paired BCa bootstrap over sequences, 9,999 resamples, seed 0).",
                       epilog="example (our DarkLighter weights against the authors', two synthdark seeds):\n"
                              "  toolkit compare runs2/synthdark/report.json runs3/synthdark/report.json \\\n"
                              "      --runs csrt_ours --reference csrt_authors --baseline csrt_identity")
    p.add_argument("reports", nargs="+", metavar="[LABEL=]REPORT.json",
                   help="reports to pool; LABEL names one in the table (default: <dataset>:<root folder>)")
    p.add_argument("--runs", type=_csv, required=True, metavar="a,b", help="the runs to compare (run folder names)")
    p.add_argument("--baseline", metavar="RUN", help="the run without enhancement (default: the identity run of "
                                                     "each run's tracker)")
    p.add_argument("--reference", metavar="RUN", help="also compare with this run, e.g. the authors' weights")
    p.add_argument("--metric", default="success_auc", choices=["success_auc", "precision_20px", "norm_precision_0.20"],
                   help="per-sequence score to compare (default: %(default)s)")
    p.add_argument("--out", type=Path, help="also write compare.json (with the per-sequence scores), .md, .csv and a "
                                             "forest plot of the gains (compare.png, .pdf) here")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("plot", formatter_class=_formatter, help="success/precision plots and gain charts",
                       description="Plot RUNS_DIR/report.json (computed first if absent): success and precision "
                                   "plots overall and per attribute, and a gain bar chart, as PNG and PDF.")
    p.add_argument("runs_dir", type=Path, metavar="RUNS_DIR")
    p.add_argument("--out", type=Path, help="output folder (default: RUNS_DIR/plots)")
    p.add_argument("--dataset", default=DEFAULT_DATASET, help="dataset, when report.json must be computed")
    p.add_argument("--root", type=Path, help="dataset root, when report.json must be computed")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("report", formatter_class=_formatter, help="a static results web site (plots, tables, frames)",
                       description="Write a self-contained static site (opens from file://) from report.json files, "
                                   "the result folders they were scored from and compare.json files: overview "
                                   "(plots, Table I/II with intervals, speed), per-sequence scores, a page per "
                                   "sequence (IoU over frames, the frames where runs disagree, night and enhanced, "
                                   "with every box; a frame scrubber) and a page per comparison.")
    p.add_argument("inputs", nargs="+", type=Path, metavar="RESULTS_OR_REPORT",
                   help="report.json, compare.json, or a folder holding one")
    p.add_argument("--out", type=Path, required=True, help="site folder (replaced whole, atomically)")
    p.add_argument("--results", type=Path, action="append", metavar="RUNS_DIR",
                   help="run folders of the i-th report, once per report (default: the report's folder if it "
                        "holds them, else runs/<dataset>)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("enhance", formatter_class=_formatter, help="enhance images with any registered enhancer",
                       description="Enhance image files (or every image in the given folders) and write each "
                                   "as a lossless PNG of the same size, OUT/<input stem>.png. Memory: lime "
                                   "refuses images over 16 M pixels (its solver needs ≈ 190 bytes per pixel); "
                                   "darklighter and zerodce at full resolution need ≈ 0.7-0.9 KB per pixel (measured "
                                   "peak: 1.9 and 2.3 GB for a 1920×1080 frame).")
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="image files or folders")
    p.add_argument("--enhancer", required=True, help="enhancer name, see `toolkit list enhancers`")
    p.add_argument("--weights", type=Path, help="enhancer weights file")
    p.add_argument("--backend", choices=["torch", "onnxruntime"], default="torch",
                   help="learned enhancers: who estimates the maps (default: %(default)s)")
    p.add_argument("--map-size", type=_map_size, metavar="N",
                   help="learned enhancers: estimate the maps on a copy whose long side is N px and upsample "
                        "them (0 = full resolution; default: 0 here, which reproduces the authors' code at any "
                        "size; `run` and `track` default to the enhancer's bounded tracking size)")
    p.add_argument("--out", type=Path, required=True, help="output folder (must not be an input folder)")
    p.set_defaults(func=cmd_enhance)

    p = sub.add_parser("export", formatter_class=_formatter, help="export DarkLighter, Zero-DCE or EnlightenGAN to ONNX",
                       description="Write the enhancer's inference graph as an ONNX model: the pruned, "
                                   "denormal-flushed convolutions, the maps and the eight iterations. Input "
                                   "'image' is float32 1×3×H×W RGB/255; outputs are 'enhanced' (clamped to "
                                   "[0, 1]) and the maps ('gains', 'noise' or 'curves'). Static H×W (--size) "
                                   "unless --dynamic-size. The graph estimates the maps at its input's size "
                                   "(full resolution; --map-size does not apply here: `run` and `track` bound "
                                   "the maps by downscaling before the graph). Run it with onnxruntime, or build a TensorRT "
                                   "engine from it (see the README); --enhancer-backend onnxruntime in `run` "
                                   "and `track` uses the same graph.",
                       epilog="example:\n  toolkit export --enhancer darklighter --format onnx --out dl.onnx "
                              "--dynamic-size")
    p.add_argument("--enhancer", required=True, choices=["darklighter", "zerodce", "enlightengan"],
                   help="which enhancer (enlightengan: outputs 'enhanced' and 'latent', static size only)")
    p.add_argument("--format", choices=["onnx"], default="onnx", help="model format (default: %(default)s)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="ONNX file to write")
    p.add_argument("--weights", type=Path, help="enhancer weights (default: the enhancer's default weights)")
    p.add_argument("--size", type=_size, default=(255, 255), metavar="HxW",
                   help="static input height and width (default: 255x255)")
    p.add_argument("--dynamic-size", action="store_true", help="symbolic batch, height and width")
    p.add_argument("--opset", type=int, default=17, help="ONNX opset (default: %(default)s)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("darken", formatter_class=_formatter, help="write a night version of a normal-light dataset",
                       description="Render every sequence of a normal-light dataset through the project's night "
                                   "camera model (linear-light exposure drop, street-lamp pools, orange cast, shot "
                                   "and read noise, 8-bit quantisation, JPEG) into OUT in the data_seq/ + anno/ "
                                   "layout, with the same ground truth, attributes.json and darken.json (all "
                                   "parameters). Deterministic for a seed; an interrupted run resumes. Load the "
                                   "result with --dataset uavdark135 --root OUT.")
    p.add_argument("--dataset", required=True, help="source dataset name, see `toolkit list datasets`")
    p.add_argument("--root", type=Path, help="source dataset root")
    p.add_argument("--out", type=Path, required=True, help="output folder (must differ from --root)")
    p.add_argument("--sequences", type=_csv, metavar="a,b", help="only these sequences")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--exposure", type=_float_pair, default=(7.0, 13.0), metavar="LO,HI",
                   help="range of the per-sequence mean brightness (grey levels 0-255) the camera's "
                        "auto-exposure settles on; real UAVDark135 frames: 7-12 (default: 7,13)")
    p.add_argument("--iv", action="store_true",
                   help="illumination variation: the light changes by 2.5-4x during each sequence (flags IV)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_darken)

    p = sub.add_parser("bench", formatter_class=_formatter, help="speed benchmarks against a baseline in the same run")
    p.add_argument("target", choices=["eval", "enhancers", "lime", "trackers", "scale"],
                   help="eval: numba kernels vs pysot's numpy loops, UAVDark135-sized; "
                        "enhancers: ms per patch and per frame, raw vs flushed weights, share of matmul peak; "
                        "lime: fast solver vs the direct sparse solve and a Python-loop assembly; "
                        "trackers: FPS of each learned tracker alone and with each enhancer on its patches; "
                        "scale: a small tracker × enhancer grid on local Ray at 1 and 2 CPUs (needs ray): "
                        "speed-up, per-frame costs, projected UAVDark135 wall time on N nodes")
    p.add_argument("--sequences", type=int, help="eval: sequences (default: 135); scale: sequences (default: 4)")
    p.add_argument("--frames", type=int,
                   help="eval: frames per sequence (default: 930); scale: frames of the rendered grid (default: 60)")
    p.add_argument("--runs", type=int, default=5, help="eval: runs (default: %(default)s)")
    p.add_argument("--cpus", type=_csv, default=["1", "2"], metavar="1,2", help="scale: CPU counts (default: 1,2)")
    p.add_argument("--trackers", type=_csv, default=["csrt", "kcf"], metavar="T[,T...]",
                   help="scale: trackers (default: csrt,kcf)")
    p.add_argument("--enhancers", type=_csv, default=["identity", "lime"], metavar="E[,E...]",
                   help="scale: enhancers (default: identity,lime)")
    p.add_argument("--dataset", help="scale: time the first --sequences sequences of this dataset instead of "
                                     "rendered night video (e.g. uavdark135 with --root)")
    p.add_argument("--root", type=Path, help="scale: dataset root")
    p.add_argument("--node-cpus", type=int, metavar="C",
                   help="scale: CPUs per node in the projection (default: this machine's)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("train", formatter_class=_formatter, help="train DarkLighter or Zero-DCE on unpaired images",
                       description="Train an enhancer with its authors' non-reference losses on random crops of "
                                   "the images in the given folders (searched recursively): Adam lr 1e-4, weight "
                                   "decay 1e-4, gradient-norm clip 0.1. Writes OUT (the state dict in the authors' "
                                   "layout: load it with --enhancer-weights / --weights), OUT's .json model card, "
                                   "and the resumable checkpoint OUT.ckpt. Batch and crop default to 32 × 256² on "
                                   "CUDA (the authors') and 8 × 128² on a CPU (chosen by measurement).")
    p.add_argument("model", choices=["darklighter", "zerodce"], help="which enhancer")
    p.add_argument("--images", nargs="+", required=True, metavar="DIR", help="folders (or files) of training images")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="weights file to write (.pth)")
    length = p.add_mutually_exclusive_group(required=True)
    length.add_argument("--epochs", type=int, help="passes over the images (× exposure variants)")
    length.add_argument("--steps", type=int, help="optimiser steps")
    p.add_argument("--batch", type=int, help="crops per step (default: 32 on CUDA, 8 on CPU)")
    p.add_argument("--crop", type=int, help="crop side in pixels (default: 256 on CUDA, 128 on CPU)")
    p.add_argument("--resume", action="store_true", help="continue from OUT.ckpt (same step counter and batches)")
    p.add_argument("--synthesize-exposures", action="store_true",
                   help="turn each normal-light image into a multi-exposure stack with the night camera model")
    p.add_argument("--exposure-factors", type=_positive_floats, metavar="F,F,...",
                   help="with --synthesize-exposures: the stack's members as multiples of the night camera's "
                        "auto-exposure (mean ≈ 10/255), e.g. 0.5,1,2,4,8,512,2048 to add over-exposed shots "
                        "as SICE's brackets have (default: 0.5,1,2,4,8)"),
    p.add_argument("--exposure-lamps", type=int, default=0, metavar="N",
                   help="with --synthesize-exposures: light each crop with 0..N neutral lamp pools besides "
                        "the ambient light, so the stacks hold spatially uneven light (default: 0, even light)")
    p.add_argument("--vgg-weights", type=Path, metavar="PATH",
                   help="darklighter: ImageNet VGG-16 state dict (torchvision layout) for the semantic loss; "
                        "without it a fixed random VGG-16-shaped network is used (recorded in the model card)")
    p.add_argument("--loss-weights", choices=["code", "paper"], default="code",
                   help="darklighter: the authors' code weights (default) or the paper's assignment")
    p.add_argument("--device", default="auto", help="cpu, cuda, cuda:N (default: cuda if available)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--init", type=Path, metavar="PATH", help="start from these weights instead of the authors' init")
    p.add_argument("--checkpoint-every", type=int, default=10, metavar="N",
                   help="write the checkpoint every N steps (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("demo", formatter_class=_formatter,
                       help="the main job on the embedded synthdark benchmark: run, evaluate, gain table, plots",
                       description="Run trackers csrt, kcf (plus nanotrack / siamapn when their weights are found) "
                                   "with identity, darklighter, lime and zerodce on synthdark's night twins and "
                                   "alone on its day twins; evaluate; print the gain table with the share of the "
                                   "day-to-night gap each enhancer recovers; write report.json, tables and plots "
                                   "to --out. Needs no download.")
    p.add_argument("--quick", action="store_true", help="two short sequences only (under 2 minutes)")
    p.add_argument("--results", type=Path, default=DEFAULT_RESULTS,
                   help="where the per-frame result files go (default: %(default)s)")
    p.add_argument("--out", type=Path, help="report, tables and plots (default: results/synthdark[/quick])")
    p.add_argument("--trackers", type=_csv, metavar="T[,T...]", help="only these trackers")
    p.add_argument("--workers", type=int, default=2, help="parallel processes (default: %(default)s)")
    p.add_argument("--force", action="store_true", help="re-run finished sequences")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("track", formatter_class=_formatter,
                       help="track one target through a video, camera or image folder (latency per stage)",
                       description="Initialise the tracker on --init at frame --start and track every later "
                                   "frame with the same per-frame code as `toolkit run`. Writes boxes.txt, "
                                   "latency.csv (decode, enhancer, tracker, total ms per frame) and "
                                   "annotated.mp4 to --out, then prints p50/p95/max latency per stage, the "
                                   "effective FPS and whether the latency budget held.",
                       epilog="examples:\n"
                              "  toolkit track --video night.mp4 --tracker nanotrack --enhancer darklighter "
                              "--init 310,180,40,60\n"
                              "  toolkit track --video 0 --tracker csrt --enhancer darklighter --mode frame "
                              "--init 300,200,50,50 --max-latency-ms 33 --show")
    p.add_argument("--video", required=True, metavar="PATH|CAMERA_INDEX",
                   help="a video file, a folder of images (sorted by name) or a camera index (live)")
    p.add_argument("--tracker", required=True, help="tracker name, see `toolkit list`")
    p.add_argument("--enhancer", default="identity", help="enhancer name (default: %(default)s)")
    p.add_argument("--init", required=True, metavar="x,y,w,h", help="the target's box on the start frame")
    p.add_argument("--mode", choices=["patch", "roi", "frame"],
                   help="where the enhancer acts (as in `toolkit run`; default: patch if the tracker supports "
                        "it, else roi)")
    p.add_argument("--roi-scale", type=float, default=4.0, metavar="K",
                   help="roi mode: window side K·sqrt(w·h) (default: %(default)s)")
    p.add_argument("--roi-feather", type=float, default=0.0, metavar="F",
                   help="roi mode: fade the enhanced window into the frame over F × its side (default: 0)")
    p.add_argument("--start", type=int, default=0, help="0-based index of the frame to initialise on (default: 0)")
    p.add_argument("--out", type=Path, help="output folder (default: runs/track/<video>_<tracker>_<enhancer>)")
    p.add_argument("--show", action="store_true", help="show the annotated frames in a window (needs a display)")
    p.add_argument("--no-video", action="store_true",
                   help="write no annotated.mp4 (and draw nothing unless --show): the onboard setting, whose "
                        "effective FPS is then the pipeline's")
    p.add_argument("--max-latency-ms", type=float, metavar="L",
                   help="live sources only: drop frames older than L ms, always processing the newest; also the "
                        "budget the summary checks (default budget: 33 ms)")
    p.add_argument("--weights", type=Path, help="tracker weights: a file, or a folder for nanotrack (its two ONNX files)")
    p.add_argument("--enhancer-weights", type=Path, help="enhancer weights file")
    p.add_argument("--enhancer-backend", choices=["torch", "onnxruntime"], default="torch",
                   help="learned enhancers: who estimates the maps (default: %(default)s)")
    p.add_argument("--map-size", type=_map_size, metavar="N", help=MAP_SIZE_TRACKING_HELP)
    p.set_defaults(func=cmd_track)
    return parser


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tracker", type=_csv, required=True, metavar="T[,T...]", help="tracker name(s), see `toolkit list`")
    p.add_argument("--enhancer", type=_csv, default=["identity"], metavar="E[,E...]",
                   help="enhancer name(s) (default: identity)")
    p.add_argument("--dataset", default=DEFAULT_DATASET, help="dataset name (default: %(default)s, needs no data)")
    p.add_argument("--root", type=Path, help="dataset root folder (required for real benchmarks)")
    p.add_argument("--dataset-seed", type=int, metavar="N",
                   help="generated datasets (synthdark, synthdark_day): the scenes of seed N, rendered into "
                        "their own cache folder (default: the seed a --root records, else 0)")
    p.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="result folder (default: %(default)s)")
    p.add_argument("--sequences", type=_csv, metavar="a,b", help="only these sequences")
    p.add_argument("--workers", type=int, help="local: parallel processes, one sequence each (default: 1); "
                                               "ray: CPUs of the local Ray instance (default: all)")
    p.add_argument("--mode", choices=["patch", "roi", "frame"],
                   help="where the enhancer acts: the tracker's own crops (patch), a window of 4·sqrt(w·h) "
                        "around the previous box (roi), or the whole frame; default: patch if the tracker "
                        "supports it, else roi")
    p.add_argument("--roi-scale", type=float, default=4.0, metavar="K",
                   help="roi mode: window side K·sqrt(w·h) (default: %(default)s)")
    p.add_argument("--roi-feather", type=float, default=0.0, metavar="F",
                   help="roi mode: fade the enhanced window into the frame over F × its side at each inner "
                        "edge, 0-0.5 (default: %(default)s, a hard edge)")
    p.add_argument("--weights", type=Path, help="tracker weights: a file, or a folder for nanotrack (its two ONNX files)")
    p.add_argument("--enhancer-weights", type=Path, help="enhancer weights file")
    p.add_argument("--enhancer-backend", choices=["torch", "onnxruntime"], default="torch",
                   help="learned enhancers: who estimates the maps (default: %(default)s)")
    p.add_argument("--map-size", type=_map_size, metavar="N", help=MAP_SIZE_TRACKING_HELP)
    p.add_argument("--name", help="run folder name, one component under RESULTS/<dataset>/ (default: "
                                  "<tracker>_<enhancer>; one combination only)")
    p.add_argument("--force", action="store_true",
                   help="re-run sequences that already have results; a run folder holding results of another "
                        "configuration (recorded in its run.json) is emptied first, instead of refused")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    ray = p.add_argument_group("running on Ray (pip install \".[ray]\")")
    ray.add_argument("--executor", choices=["local", "ray"], default="local",
                     help="local: this machine's processes (default); ray: one Ray task per tracker × enhancer × "
                          "sequence job, results written here")
    ray.add_argument("--ray-address", metavar="ADDRESS",
                     help="join this Ray cluster (auto, HOST:PORT or ray://HOST:PORT), or local: start an "
                          "instance for the run (default: $RAY_ADDRESS if set, as under `ray job submit`, else local)")
    ray.add_argument("--cpus-per-job", type=float, default=1, metavar="N",
                     help="CPUs each task reserves, and its thread count (default: %(default)g)")
    ray.add_argument("--gpus-per-job", type=float, default=0, metavar="F",
                     help="GPUs (fractions allowed) each task reserves; learned plug-ins then run on cuda "
                          "(default: %(default)g)")
    ray.add_argument("--max-retries", type=int, default=3, metavar="N",
                     help="times a task is retried when its worker process dies (default: %(default)s)")


def load_dataset(name: str, root: Optional[Path], seed: Optional[int] = None):
    from toolkit.registry import create_dataset

    params = {} if root is None else {"root": root}
    if seed is not None:
        if not _accepts("dataset", name, "seed"):
            raise ToolkitError(f"dataset {name} is not generated from a seed: --dataset-seed does not apply")
        params["seed"] = seed
    return create_dataset(name, **params)


def _accepts(kind: str, name: str, param: str) -> bool:
    from toolkit.registry import accepts_parameter

    return accepts_parameter(kind, name, param, unreadable=True)  # pass it and let the factory decide


def _weights_param(kind: str, name: str, path: Optional[Path]) -> dict:
    if path is None:
        return {}
    if not path.exists():  # a file, or a folder for plug-ins whose weights are several files (nanotrack)
        raise ToolkitError(f"{kind} weights not found", path)
    if not _accepts(kind, name, "weights"):
        raise ToolkitError(f"{kind} {name} has no learned weights: --{'weights' if kind == 'tracker' else 'enhancer-weights'} does not apply")
    return {"weights": str(path)}


def _enhancer_params(name: str, weights: Optional[Path], backend: Optional[str], flag: str) -> dict:
    """Keyword parameters for enhancer ``name`` from the weights and backend options."""
    params = _weights_param("enhancer", name, weights)
    if backend is not None and backend != "torch":
        if not _accepts("enhancer", name, "backend"):
            raise ToolkitError(f"enhancer {name} has no exported model: {flag} applies to darklighter and zerodce")
        params["backend"] = backend
    return params


def _map_size_param(name: str, size: Optional[int], explicit: bool = True) -> dict:
    """``map_size`` for enhancer ``name`` from ``--map-size`` (0 = full resolution, None = its default).
    ``explicit``: the user gave the flag, so an enhancer without maps is an error, not ignored."""
    if size is None:
        return {}
    from toolkit.registry import accepts_parameter

    if accepts_parameter("enhancer", name, "map_size", unreadable=False):
        return {"map_size": size or None}
    if explicit:
        raise ToolkitError(f"enhancer {name} estimates no maps: --map-size does not apply")
    return {}


def specs_from_args(args) -> list:
    from toolkit.runner import RunSpec

    if args.name and len(args.tracker) * len(args.enhancer) > 1:
        raise ToolkitError("--name needs exactly one tracker and one enhancer")
    if args.name is not None:
        from toolkit.io import safe_component

        safe_component(args.name, "run")  # it becomes a folder under --results: no separator, no ..
    return [RunSpec(tracker=t, enhancer=e, mode=args.mode, name=args.name, roi_scale=args.roi_scale,
                    roi_feather=args.roi_feather, tracker_params=_weights_param("tracker", t, args.weights),
                    enhancer_params={**_enhancer_params(e, args.enhancer_weights, args.enhancer_backend,
                                                        "--enhancer-backend"),
                                     **_map_size_param(e, args.map_size, explicit=len(args.enhancer) == 1)})
            for t in args.tracker for e in args.enhancer]


def cmd_run(args) -> int:
    from toolkit.runner import Interrupted, JobsFailed, LocalExecutor, run, stop_on_signals

    if args.workers is not None and args.workers < 1:
        raise ToolkitError("--workers must be at least 1")
    if args.executor == "ray":
        from toolkit.ray_executor import RayExecutor

        executor = RayExecutor(address=args.ray_address, num_cpus=args.workers, cpus_per_job=args.cpus_per_job,
                               gpus_per_job=args.gpus_per_job, max_retries=args.max_retries)
    else:
        given = [flag for flag, value, default in (("--ray-address", args.ray_address, None),
                                                   ("--cpus-per-job", args.cpus_per_job, 1),
                                                   ("--gpus-per-job", args.gpus_per_job, 0),
                                                   ("--max-retries", args.max_retries, 3)) if value != default]
        if given:
            raise ToolkitError(f"{', '.join(given)} only appl{'ies' if len(given) == 1 else 'y'} to --executor ray")
        executor = LocalExecutor(args.workers or 1)
    specs = specs_from_args(args)
    dataset = load_dataset(args.dataset, args.root, args.dataset_seed).select(args.sequences)
    try:
        with stop_on_signals():  # SIGTERM/SIGHUP unwind as Ctrl-C does: workers stopped, nothing partial left
            folders = run(dataset, specs, args.results, force=args.force, progress=not args.no_progress,
                          executor=executor)
    except Interrupted as stop:
        print(f"toolkit: stopped by {stop.signame} (finished sequences are kept; run again to resume)",
              file=sys.stderr)
        return 128 + stop.signum
    except JobsFailed as failed:
        for name, folder in failed.folders.items():
            print(f"{name}: {folder}")
        print(failed.summary.line())
        print(f"toolkit: {failed.summary.failed} job(s) failed (finished ones are kept; run again to retry them):",
              file=sys.stderr)
        for failure in failed.summary.failures:
            print(f"  {failure}", file=sys.stderr)
        return 1
    for name, folder in folders.items():
        print(f"{name}: {folder}")
    print(folders.summary.line())
    return 0


def cmd_list(args) -> int:
    from toolkit.registry import DATASETS, ENHANCERS, TRACKERS

    kinds = {"trackers": TRACKERS, "enhancers": ENHANCERS, "datasets": DATASETS}
    for kind, registry in kinds.items():
        if args.kind and args.kind != kind:
            continue
        print(f"{kind}:")
        for entry in registry:
            ok, why = entry.availability()
            status = "ready" if ok else f"not runnable: {why}"
            source = "" if entry.source == "builtin" else f" [{entry.source}]"
            maps = _map_size_default(entry) if kind == "enhancers" else ""
            print(f"  {entry.name:<16} {status:<10} {entry.description}{source}{maps}")
    return 0


def _map_size_default(entry) -> str:
    """Which map size each command uses for a learned enhancer (``--map-size``), as ``toolkit list`` shows it."""
    import inspect

    try:
        parameter = inspect.signature(entry.factory).parameters.get("map_size")
    except (TypeError, ValueError):
        return ""
    if parameter is None or parameter.default is inspect.Parameter.empty:
        return ""
    tracking = f"{parameter.default} px" if parameter.default else "full resolution"
    return f" [maps: run/track {tracking}, enhance full resolution; --map-size N]"


def _read_json(path: Path, what: str):
    import json

    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ToolkitError(f"{what} not found", path) from None
    except json.JSONDecodeError as exc:
        raise ToolkitError(f"invalid JSON: {exc.msg}", path, exc.lineno) from None


def cmd_eval(args) -> int:
    from toolkit.evaluation.report import compare_reports, evaluate, save_report
    from toolkit.evaluation.tables import to_markdown, write_tables

    dataset = load_dataset(args.dataset, args.root, args.dataset_seed).select(args.sequences)
    runs_dir = args.results or DEFAULT_RESULTS / dataset.name
    report = evaluate(dataset, runs_dir, runs=args.runs, convention=args.convention, baseline=args.baseline,
                      allow_length_mismatch=args.allow_length_mismatch, whole_dataset=not args.sequences)
    if args.day_report:
        from toolkit.evaluation.report import add_gap_recovered

        add_gap_recovered(report, _read_json(args.day_report, "day report"))
    out = args.out or runs_dir
    save_report(report, out)
    tables = write_tables(report, out)
    print(f"{report['convention']} convention, {dataset.name}: {len(dataset)} sequences, {dataset.num_frames} frames")
    print(to_markdown(tables["scores"]))
    if len(tables["gains"]):
        print(to_markdown(tables["gains"]))
    print(f"report: {out / 'report.json'}")
    if args.check:
        expected = _read_json(args.check, "expected report")
        problems = compare_reports(report, expected, args.tol, curves=not args.no_curves)
        if problems:
            print(f"check FAILED against {args.check}: {len(problems)} value(s) moved beyond {args.tol:g}")
            for line in problems:
                print("  " + line)
            return 1
        print(f"check passed against {args.check} (tol {args.tol:g})")
    return 0


def cmd_compare(args) -> int:
    from toolkit.evaluation.compare import compare, report_label, to_markdown, write_comparison

    reports = []
    for item in args.reports:
        label, sep, path = item.partition("=")
        if not sep or Path(item).is_file():  # a file whose name holds "=" is a file, not LABEL=
            label, path = None, item
        path = Path(path)
        report = _read_json(path, "report")
        if not isinstance(report, dict) or "runs" not in report:
            raise ToolkitError("not a report.json written by `toolkit eval` (no runs)", path)
        reports.append((label or report_label(report, path), report, path))
    result = compare(reports, args.runs, baseline=args.baseline, reference=args.reference, metric=args.metric)
    print(to_markdown(result))
    if args.out:
        from toolkit.plots import comparison_chart

        paths = write_comparison(result, args.out) + comparison_chart(result, args.out / "compare")
        print(f"written: {', '.join(str(p) for p in paths)}")
    return 0


def cmd_plot(args) -> int:
    import json

    from toolkit.evaluation.report import evaluate, save_report
    from toolkit.plots import plot_report

    path = args.runs_dir / "report.json"
    if path.exists():
        try:
            report = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ToolkitError(f"invalid JSON: {exc.msg}", path, exc.lineno) from None
    else:
        report = evaluate(load_dataset(args.dataset, args.root), args.runs_dir)
        save_report(report, args.runs_dir)
    paths = plot_report(report, args.out or args.runs_dir / "plots")
    print(f"{len(paths)} files written to {paths[0].parent}")
    return 0


def cmd_report(args) -> int:
    from toolkit.report_site import build_site, resolve_sources

    reports, compares = resolve_sources(args.inputs, args.results, DEFAULT_RESULTS)
    print(f"open {build_site(reports, compares, args.out).resolve()}")
    return 0


def cmd_bench(args) -> int:
    from toolkit import bench

    if args.target == "enhancers":
        return bench.bench_enhancers()
    if args.target == "lime":
        return bench.bench_lime()
    if args.target == "trackers":
        from toolkit.bench_trackers import bench_trackers

        return bench_trackers()
    if args.target == "scale":
        from toolkit.bench_scale import bench_scale

        try:
            cpus = tuple(int(c) for c in args.cpus)
        except ValueError:
            raise ToolkitError(f"--cpus must list CPU counts, e.g. 1,2; got {','.join(args.cpus)}") from None
        return bench_scale(cpus=cpus, trackers=tuple(args.trackers), enhancers=tuple(args.enhancers),
                           sequences=4 if args.sequences is None else args.sequences,
                           frames=60 if args.frames is None else args.frames, dataset=args.dataset,
                           root=args.root, node_cpus=args.node_cpus)
    return bench.bench_eval(sequences=135 if args.sequences is None else args.sequences,
                            frames=930 if args.frames is None else args.frames, runs=args.runs)


def cmd_darken(args) -> int:
    from datasets.darken import darken_dataset

    dataset = load_dataset(args.dataset, args.root).select(args.sequences)
    out = darken_dataset(dataset, args.out, seed=args.seed, exposure=args.exposure, iv=args.iv,
                         progress=not args.no_progress)
    print(f"{len(dataset)} sequences written to {out} (load with --dataset uavdark135 --root {out})")
    return 0


def cmd_enhance(args) -> int:
    import cv2
    from tqdm import tqdm

    from datasets.base import list_images, read_image
    from toolkit.io import atomic_write_bytes
    from toolkit.registry import create_enhancer

    files = []
    for item in args.inputs:
        if item.is_dir():
            files += list_images(item)
        elif item.is_file():
            files.append(item)
        else:
            raise ToolkitError("input not found", item)
    if not files:
        raise ToolkitError("no images in the given inputs")
    stems = [f.stem for f in files]
    clash = sorted({s for s in stems if stems.count(s) > 1})
    if clash:
        raise ToolkitError(f"several inputs would write {clash[0]}.png; enhance them into separate folders")
    out = args.out.resolve()
    folders = {item.resolve() for item in args.inputs if item.is_dir()}
    overwritten = sorted(str(f) for f in files if (out / f"{f.stem}.png") == f.resolve())
    if out in folders or overwritten:
        where = overwritten[0] if overwritten else str(out)
        raise ToolkitError("--out would write over the inputs; choose another output folder", where)
    enhancer = create_enhancer(args.enhancer, **_enhancer_params(args.enhancer, args.weights, args.backend,
                                                                 "--backend"),
                               **_map_size_param(args.enhancer, 0 if args.map_size is None else args.map_size,
                                                 explicit=args.map_size is not None))
    for path in tqdm(files, desc=args.enhancer, unit="image", disable=None):
        ok, png = cv2.imencode(".png", enhancer(read_image(path)))
        if not ok:
            raise ToolkitError("PNG encoding failed", path)
        atomic_write_bytes(args.out / f"{path.stem}.png", png.tobytes())
    print(f"{len(files)} images written to {args.out}")
    return 0


def cmd_export(args) -> int:
    from enhancers.export import export_onnx, output_names
    from toolkit.registry import create_enhancer

    enhancer = create_enhancer(args.enhancer, **_weights_param("enhancer", args.enhancer, args.weights))
    path = export_onnx(enhancer, args.out, None if args.dynamic_size else args.size, args.opset)
    size = "dynamic batch×3×H×W" if args.dynamic_size else f"1×3×{args.size[0]}×{args.size[1]}"
    print(f"{path}: {path.stat().st_size / 1024:.0f} KiB, opset {args.opset}, input image {size}, outputs "
          f"{', '.join(output_names(enhancer))}; weights {enhancer.weights} ({enhancer.flushed_weights} weights "
          f"|w| < 1e-30 flushed, {enhancer.fast.macs_per_pixel:,} of {enhancer.fast.full_macs_per_pixel:,} MAC/px after pruning)")
    return 0


def cmd_train(args) -> int:
    from toolkit.train import TrainConfig, card_path, checkpoint_path, train

    if args.exposure_factors and not args.synthesize_exposures:
        raise ToolkitError("--exposure-factors needs --synthesize-exposures")
    if args.exposure_lamps and not args.synthesize_exposures:
        raise ToolkitError("--exposure-lamps needs --synthesize-exposures")

    config = TrainConfig(model=args.model, images=[str(p) for p in args.images], out=str(args.out),
                         steps=args.steps, epochs=args.epochs, batch=args.batch, crop=args.crop,
                         seed=args.seed, synthesize_exposures=args.synthesize_exposures,
                         **({"exposure_factors": args.exposure_factors} if args.exposure_factors else {}),
                         exposure_lamps=args.exposure_lamps,
                         vgg_weights=str(args.vgg_weights) if args.vgg_weights else None,
                         loss_weights=args.loss_weights, device=args.device,
                         checkpoint_every=max(1, args.checkpoint_every),
                         init=str(args.init) if args.init else None)
    try:
        card = train(config, resume=args.resume, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"toolkit: interrupted; checkpoint kept in {checkpoint_path(args.out)} (continue with --resume)",
              file=sys.stderr)
        return 130
    final = ", ".join(f"{k} {v:.4g}" for k, v in card["losses_final"].items())
    print(f"{card['steps']} steps ({card['epochs']:g} epochs) in {card['wall_time_s']:.0f} s; final losses: {final}")
    print(f"weights: {args.out}  model card: {card_path(args.out)}")
    return 0


def cmd_track(args) -> int:
    from toolkit.runner import RunSpec
    from toolkit.track import parse_box, track_video

    init_box = parse_box(args.init)
    spec = RunSpec(tracker=args.tracker, enhancer=args.enhancer, mode=args.mode, roi_scale=args.roi_scale,
                   roi_feather=args.roi_feather, tracker_params=_weights_param("tracker", args.tracker, args.weights),
                   enhancer_params={**_enhancer_params(args.enhancer, args.enhancer_weights,
                                                       args.enhancer_backend, "--enhancer-backend"),
                                    **_map_size_param(args.enhancer, args.map_size)})
    stem = f"camera{args.video.strip()}" if args.video.strip().isdigit() else (Path(args.video).stem or "video")
    out = args.out if args.out is not None else DEFAULT_RESULTS / "track" / f"{stem}_{args.tracker}_{args.enhancer}"
    summary = track_video(args.video, spec, init_box, out, start=args.start, show=args.show,
                          max_latency_ms=args.max_latency_ms, video_out=not args.no_video)
    for line in summary.lines():
        print(line)
    print(f"outputs: {out}/boxes.txt, latency.csv" + ("" if args.no_video else ", annotated.mp4"))
    return 0


def cmd_demo(args) -> int:
    from toolkit.demo import demo

    demo(results=args.results, out=args.out, quick=args.quick, workers=args.workers, force=args.force,
         trackers=args.trackers, progress=not args.no_progress)
    return 0


def main(argv: Optional[list[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args) or 0
    except ToolkitError as exc:
        if os.environ.get("TOOLKIT_DEBUG"):
            raise
        print(f"toolkit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("toolkit: interrupted (finished sequences are kept; run again to resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
