"""Speed benchmarks: each times the project's code against a baseline in the same process and prints the ratio.

``bench_eval``: a UAVDark135-sized result set (135 sequences × ~930 frames × 5 runs, seeded) scored by
the numba kernels and by the straightforward numpy implementation of pysot's loops
(:mod:`toolkit.evaluation.reference`); the numbers must be identical. Then the whole evaluation,
file parsing included, from files on disk.

``bench_enhancers``: each enhancer's entry, which lives with the plug-in (``enhancers/<name>/bench.py``)
and is declared in its registry row, so this module names no enhancer.
``bench_lime``: LIME's solver against the direct sparse solve and the Python-loop port.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from datasets.base import Dataset, Sequence
from toolkit.core.paths import SHARED_DATA
from toolkit.core.timing import best_seconds
from toolkit.evaluation import reference
from toolkit.evaluation.conventions import get_convention
from toolkit.core.io import atomic_write_text, format_boxes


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


def _numba_layer_started() -> bool:
    import numba

    try:
        numba.threading_layer()
        return True
    except ValueError:  # no parallel region has run yet in this process
        return False


def _time(fn, repeat: int = 3) -> float:
    """Best of ``repeat`` calls in seconds; every caller here has run ``fn`` once already."""
    return best_seconds(fn, repeat, warm_up=False)


def bench_eval(sequences: int = 135, frames: int = 930, runs: int = 5) -> int:
    from toolkit.evaluation.report import evaluate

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

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        seqs = []
        for i, gt in enumerate(gts):
            name = f"seq{i:03d}"
            atomic_write_text(root / "anno" / f"{name}.txt", format_boxes(gt))
            seqs.append(Sequence(name, gt))
            for r in range(runs):
                atomic_write_text(root / "runs" / f"run{r}" / f"{name}.txt", format_boxes(outs[r][i]))
        dataset = Dataset("bench", root, seqs)
        evaluate(dataset, root / "runs")
        t_whole = _time(lambda: evaluate(dataset, root / "runs"), repeat=2)
    print(f"  whole evaluation from files (parsing, all attributes, report): {t_whole * 1000:.1f} ms "
          f"({total / t_whole / 1e6:.2f} M frames/s)")
    return 0 if identical else 1


def bench_enhancers(repeat: int = 5, threads: tuple = (1, 2)) -> int:
    """Every enhancer's own bench entry (the ``bench=`` of its row in :mod:`enhancers`, or of its
    ``@register_enhancer``), in the order the plug-ins were declared: each prints its lines (plain
    module vs fast path, ms per patch and frame, share of the fp32 matmul peak at each of ``threads``,
    best of ``repeat``) and says whether its checks passed. 1 if any failed, else 0."""
    from toolkit.core.registry import ENHANCERS

    passed = True
    for entry in ENHANCERS.in_declared_order():
        if entry.bench is not None:
            passed = entry.bench(threads=tuple(threads), repeat=repeat) and passed  # every entry runs
    return 0 if passed else 1


def bench_lime(repeat: int = 5) -> int:
    """LIME's illumination refinement: the public port's Python-loop assembly vs the direct sparse
    reference vs the default multigrid solver (best of ``repeat``), and the multigrid's relative
    error ‖t − t_ref‖/‖t_ref‖ against the reference (must be ≤ 1e-3)."""
    import os

    import cv2
    import numba

    from enhancers.lime import LIME, measure

    shared = SHARED_DATA
    lime_dir, night_dir = shared / "lime_lowlight", shared / "uavdark135_person11"
    if not lime_dir.is_dir() or not night_dir.is_dir():
        print(f"lime: reference images not found under {shared}")
        return 1
    day = cv2.imread(str(lime_dir / "1.png"))
    night = cv2.imread(str(night_dir / "00001.jpg"))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    threads = numba.get_num_threads()
    print(f"lime: alpha {measure.ALPHA:g}, strategy III (sigma 2), eps 1e-3; best of {repeat} (multigrid: {2 * repeat}); "
          f"load average {load:.2f} on {os.cpu_count()} CPUs; numba {threads} thread(s), "
          f"{numba.threading_layer() if _numba_layer_started() else 'threading layer not started yet'}")
    worst = 0.0
    problem = measure.Problem.from_bgr(cv2.resize(day, (255, 255), interpolation=cv2.INTER_AREA))
    measure.timed_refinement(problem, "multigrid")()  # compile / load the cached kernels
    t_loop_asm = _time(measure.timed_assembly(problem, "loop port"), repeat=max(1, repeat // 2))
    t_loop = _time(measure.timed_refinement(problem, "loop port"), repeat=max(1, repeat // 2))
    t_vec_asm = _time(measure.timed_assembly(problem, "vectorised"), repeat)
    t_direct = _time(measure.timed_refinement(problem, "reference"), repeat=max(1, repeat // 2))
    print("  255×255 (LIME image 1), weights + assembly + solve:")
    print(f"    Python-loop assembly (public port) + spsolve: {t_loop * 1000:8.1f} ms "
          f"(assembly alone {t_loop_asm * 1000:.1f} ms)")
    print(f"    vectorised assembly + SuperLU (reference):    {t_direct * 1000:8.1f} ms "
          f"(assembly alone {t_vec_asm * 1000:.2f} ms)")
    print("  multigrid (default) — refine: weights + solve; frame: the whole enhancer, uint8 to uint8")
    enhancer = LIME()
    for label, bgr in (("127×127", cv2.resize(day, (127, 127), interpolation=cv2.INTER_AREA)),
                       ("255×255", cv2.resize(day, (255, 255), interpolation=cv2.INTER_AREA)),
                       ("287×287", cv2.resize(day, (287, 287), interpolation=cv2.INTER_AREA)),
                       ("960×540 night", cv2.resize(night, (960, 540), interpolation=cv2.INTER_AREA))):
        problem = measure.Problem.from_bgr(bgr)
        accuracy = measure.multigrid_accuracy(problem)
        worst = max(worst, accuracy.relative_error)
        t_fast = _time(measure.timed_refinement(problem, "multigrid"), 2 * repeat)
        t_frame = _time(lambda: enhancer(bgr), 2 * repeat)
        one = ""
        if threads > 1:  # the same solve on one thread (as in the runner's worker processes)
            numba.set_num_threads(1)
            try:
                one = f"   frame on 1 thread {_time(lambda: enhancer(bgr), 2 * repeat) * 1000:6.1f} ms"
            finally:
                numba.set_num_threads(threads)
        ratio = (f"   {t_loop / t_fast:5.1f}x faster than the loop port, {t_direct / t_fast:4.1f}x than the "
                 f"reference" if label == "255×255" else "")
        print(f"    {label:<14} refine {t_fast * 1000:7.1f} ms   frame {t_frame * 1000:7.1f} ms   "
              f"{accuracy.iterations:2d} iterations   rel. error {accuracy.relative_error:.1e} "
              f"(guaranteed ≤ {accuracy.guaranteed:.1e})"
              f"{one}{ratio}")
    print("  relative error on every LIME image (long side 512) and night crops:")
    cases = {p.stem: cv2.imread(str(p)) for p in sorted(lime_dir.glob("*.png"), key=lambda p: int(p.stem))}
    cases = {k: cv2.resize(v, None, fx=512 / max(v.shape[:2]), fy=512 / max(v.shape[:2]),
                           interpolation=cv2.INTER_AREA) for k, v in cases.items()}
    cases.update({"night 287² lit": night[400:687, 800:1087], "night 287² dark": night[:287, :287],
                  "night 00235 480×270": cv2.resize(cv2.imread(str(night_dir / "00235.jpg")), (480, 270),
                                                    interpolation=cv2.INTER_AREA)})
    errors = []
    for name, bgr in cases.items():
        error = measure.multigrid_accuracy(measure.Problem.from_bgr(bgr)).relative_error
        errors.append(f"{name}: {error:.1e}")
        worst = max(worst, error)
    print("    " + ", ".join(errors))
    print(f"  worst relative error {worst:.1e} (limit 1e-3)")
    return 0 if worst <= 1e-3 else 1
