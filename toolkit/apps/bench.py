"""Speed benchmarks: each times the project's code against a baseline in the same process and prints the ratio.

``bench_eval``: a UAVDark135-sized result set (135 sequences × ~930 frames × 5 runs, seeded) scored by
the numba kernels and by the straightforward numpy implementation of pysot's loops
(:mod:`toolkit.evaluation.reference`); the numbers must be identical. Then the whole evaluation from
files on disk in UAVDark135's layout (annotations, a pysot dataset JSON of attributes, result files):
pysot's, reading the files its way (:func:`pysot_whole_evaluation`), against ours (the dataset
loader, ``evaluate`` with its file:line checks, every attribute, ``report.json``); the overall and
per-attribute scores must be identical too.

``bench_enhancers``: each enhancer's entry, which lives with the plug-in (``enhancers/<name>/bench.py``)
and is declared in its registry row, so this module names no enhancer.
LIME's solver against the direct sparse solve and the Python-loop port (``toolkit bench lime``) is
:func:`enhancers.lime.bench.bench_solver`, with LIME.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Optional

import numpy as np

from toolkit.core.errors import ToolkitError
from toolkit.core.timing import best_seconds
from toolkit.evaluation import reference
from toolkit.evaluation.conventions import get_convention
from toolkit.core.io import atomic_write_text, format_boxes
from toolkit.evaluation.metrics import NORM_PRECISION, PRECISION, SUCCESS


def synthetic_results(sequences: int, frames: int, runs: int, seed: int = 0):
    """Ground truth random walks and noisy tracker outputs with drift, losses and NaN rows."""
    rng = np.random.default_rng(seed)
    gts, outs = [], [[] for _ in range(runs)]
    for s in range(sequences):
        n = int(frames + rng.integers(-frames // 3, frames // 3 + 1))
        wh = np.exp(np.cumsum(rng.normal(0, 0.01, (n, 2)), axis=0)) * rng.uniform(15, 120, 2)
        xy = np.cumsum(rng.normal(0, 3, (n, 2)), axis=0) + rng.uniform(200, 800, 2)
        gt = np.round(np.c_[xy, wh], 0)
        gt[rng.random(n) < 0.01] = np.nan
        gts.append(gt)
        for r in range(runs):
            out = gt + rng.normal(0, 2 + 3 * r, gt.shape)
            lost = rng.random() < 0.3
            if lost:
                start = rng.integers(0, n)
                out[start:, :2] += rng.normal(0, 80, 2)
            out[0] = gt[0]
            outs[r].append(np.nan_to_num(out, nan=0.0))
    return gts, outs


def _time(fn, repeat: int = 3) -> float:
    """Best of ``repeat`` calls in seconds; every caller here has run ``fn`` once already."""
    return best_seconds(fn, repeat, warm_up=False)


#: the five attribute labels of UAVDark135, drawn at random per sequence for the synthetic set
_ATTRIBUTES = ("IV", "VC", "FM", "OCC", "LR")


def _write_benchmark(root: Path, gts: list, outs: list, seed: int = 0) -> list[str]:
    """UAVDark135's layout under ``root``: ``anno/<seq>.txt``, a pysot-style ``UAVDark135.json`` holding
    each sequence's ``attr`` list, and ``runs/run<r>/<seq>.txt`` written as pysot's test script writes
    results (``str()`` of each value, comma separated). Returns the run names."""
    import json

    rng = np.random.default_rng(seed)
    meta = {}
    for i, gt in enumerate(gts):
        name = f"seq{i:03d}"
        atomic_write_text(root / "anno" / f"{name}.txt", format_boxes(gt))
        meta[name] = {"attr": [a for a in _ATTRIBUTES if rng.random() < 0.4]}
        for r, out in enumerate(outs):
            atomic_write_text(root / "runs" / f"run{r}" / f"{name}.txt", format_boxes(out[i]))
    atomic_write_text(root / "UAVDark135.json", json.dumps(meta))
    return [f"run{r}" for r in range(len(outs))]


def _pysot_read_rows(path: Path, numbers) -> list:
    with open(path) as f:
        return [numbers(x.strip().split(",")) for x in f.readlines()]


def _pysot_gt_fields(fields: list) -> list:
    """The night-tracking forks' reading of ``anno/<seq>.txt`` (vision4robotics' UAVDark70 / NAT
    loaders): each field as an int, else as a float."""
    row = []
    for x in fields:
        try:
            row.append(int(x))
        except ValueError:
            row.append(float(x))
    return row


def pysot_whole_evaluation(root: Path, trackers: list[str]) -> dict:
    """pysot's OPE evaluation from the files, as its toolkit does it (STVIR/pysot ``toolkit/``, with the
    UAV forks' dataset loader): ground truth read line by line into lists; the attribute lists from the
    dataset JSON; then ``eval_success``, ``eval_precision`` and ``eval_norm_precision`` one after the
    other, each reading every result file again (``Video.load_tracker(..., store=False)``: its rows
    are ``list(map(float, line.strip().split(',')))``) and scoring it with the per-threshold loops
    (:mod:`toolkit.evaluation.reference`); then ``show_result``'s means over all sequences and, as the
    per-attribute plots compute them, over each attribute's sequences. One process (``--num 1``).
    Returns {tracker: {subset: (success AUC, precision at 20 px, normalised precision at 0.20)}}."""
    import json

    names = sorted(p.stem for p in (root / "anno").glob("*.txt"))
    gt_trajs = {n: _pysot_read_rows(root / "anno" / f"{n}.txt", _pysot_gt_fields) for n in names}
    with open(root / "UAVDark135.json") as f:
        meta = json.load(f)
    attr = {"ALL": names}
    for n in names:
        for a in meta[n]["attr"]:
            attr.setdefault(a, []).append(n)

    def each_video(curve):
        ret = {}
        for tracker in trackers:
            ret_ = {}
            for n in names:
                gt_traj = np.array(gt_trajs[n])
                tracker_traj = np.array(_pysot_read_rows(root / "runs" / tracker / f"{n}.txt",
                                                         lambda fields: list(map(float, fields))))
                ret_[n] = curve(gt_traj, tracker_traj)
            ret[tracker] = ret_
        return ret

    with np.errstate(all="ignore"):
        success = each_video(reference.success_curve)
        precision = each_video(reference.precision_curve)
        norm = each_video(reference.norm_precision_curve)
    scores = {}
    for tracker in trackers:
        scores[tracker] = {}
        for subset, videos in attr.items():
            pick = [[v for k, v in ret[tracker].items() if k in videos] for ret in (success, precision, norm)]
            scores[tracker][subset] = (float(np.mean(pick[0])), float(np.mean(pick[1], axis=0)[20]),
                                       float(np.mean(pick[2], axis=0)[20]))
    return scores


def _our_scores(report: dict) -> dict:
    out = {}
    for run, entry in report["runs"].items():
        subsets = {"ALL": entry["overall"], **entry["attributes"]}
        out[run] = {k: (v[SUCCESS.key], v[PRECISION.key], v[NORM_PRECISION.key]) for k, v in subsets.items()}
    return out


def bench_eval(sequences: int, frames: int, runs: int, repeat: int = 3) -> int:
    """The numba kernels against pysot's per-threshold loops on the same arrays, then the whole
    evaluation from files (:func:`pysot_whole_evaluation` against ``load_uavdark135`` + ``evaluate``
    + writing ``report.json``), each best of ``repeat`` in this process (``toolkit bench`` prints the
    machine's line first). 0 when every number is identical."""
    import os

    from datasets.uavdark import load_uavdark135
    from toolkit.evaluation.report import evaluate, save_report

    gts, outs = synthetic_results(sequences, frames, runs)
    total = sum(len(g) for g in gts) * runs
    conv = get_convention("pysot")
    pairs = [(g, o) for r in range(runs) for g, o in zip(gts, outs[r])]

    def numba_curves():
        return [conv.curves(g, o, float(len(g))) for g, o in pairs]

    def numpy_curves():
        with np.errstate(all="ignore"):
            return [(reference.success_curve(g, o), reference.precision_curve(g, o),
                     reference.norm_precision_curve(g, o)) for g, o in pairs]

    numba_curves()  # compile (or load the cached kernels) outside the timing
    a, b = numba_curves(), numpy_curves()
    identical = all(np.array_equal(x, y) for pa, pb in zip(a, b) for x, y in zip(pa, pb))
    t_numba, t_numpy = _time(numba_curves), _time(numpy_curves)
    print(f"eval kernels: {runs} runs × {sequences} sequences, {total} result frames")
    print(f"  numpy (pysot's per-threshold loops): {t_numpy * 1000:9.1f} ms")
    print(f"  numba kernels:                       {t_numba * 1000:9.1f} ms")
    print(f"  speed-up: {t_numpy / t_numba:.1f}x   identical numbers: {identical}")

    def ours(root: Path) -> dict:
        report = evaluate(load_uavdark135(root), root / "runs")
        save_report(report, root / "out")
        return report

    with tempfile.TemporaryDirectory() as tmp:
        warm_up, root = Path(tmp) / "warm-up", Path(tmp) / "bench"
        _write_benchmark(warm_up, gts[:2], [out[:2] for out in outs])
        ours(warm_up)  # imports and the scanner's compiled code, on other files
        trackers = _write_benchmark(root, gts, outs)
        size = sum(p.stat().st_size for p in root.rglob("*.txt")) / 1e6
        start = time.perf_counter()
        report = ours(root)  # the first read of these files (nothing keeps parsed arrays between calls)
        t_first = time.perf_counter() - start
        t_ours = min(t_first, _time(lambda: ours(root), repeat))
        pysot = pysot_whole_evaluation(root, trackers)
        t_pysot = _time(lambda: pysot_whole_evaluation(root, trackers), max(1, repeat - 1))
        same = _our_scores(report) == pysot
    print(f"whole evaluation from files: {len(gts)} annotation + {sequences * runs} result files ({size:.0f} MB), "
          f"{len(report['attribute_sequences'])} attributes; load average {os.getloadavg()[0]:.2f}")
    print(f"  pysot (reads, its loops, means over all and each attribute): {t_pysot * 1000:9.1f} ms")
    print(f"  ours (reads with file:line checks, kernels, report.json):    {t_ours * 1000:9.1f} ms "
          f"(first call {t_first * 1000:.1f} ms, {total / t_ours / 1e6:.2f} M frames/s)")
    print(f"  speed-up: {t_pysot / t_ours:.1f}x (first call {t_pysot / t_first:.1f}x)   identical numbers: {same}")
    return 0 if identical and same else 1


def bench_enhancers(repeat: int = 5, threads: tuple = (1, 2), names: Optional[list] = None) -> int:
    """Every enhancer's own bench entry (its extras' ``"bench"``, a ``"module:function"``, in its declaration
    (a built-in's package) or its ``@register_enhancer``; or the function itself), in the order the plug-ins
    were declared, or only those of ``names``: each prints its lines (plain module vs fast path, ms
    per patch and frame, share of the fp32 matmul peak at each of ``threads``, best of ``repeat``) and
    says whether its checks passed. 1 if any failed, else 0; a name without an entry is one line."""
    from toolkit.core.registry import ENHANCERS, resolve_target

    benched = [entry.name for entry in ENHANCERS.in_declared_order() if "bench" in entry.extras]
    unknown = [name for name in names or () if name not in benched]
    if unknown:
        raise ToolkitError(f"bench enhancers: no bench entry for {', '.join(unknown)} (entries: {', '.join(benched)})")
    passed = True
    for entry in ENHANCERS.in_declared_order():
        bench = entry.extras.get("bench")
        if bench is not None and (not names or entry.name in names):
            bench = resolve_target(bench) if isinstance(bench, str) else bench
            passed = bench(threads=tuple(threads), repeat=repeat) and passed  # every entry runs
    return 0 if passed else 1
