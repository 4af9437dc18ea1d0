"""Speed benchmarks: each times the project's code against a baseline in the same process and prints the ratio.

``bench_eval``: a UAVDark135-sized result set (135 sequences × ~930 frames × 5 runs, seeded) scored by
the numba kernels and by the straightforward numpy implementation of pysot's loops
(:mod:`toolkit.evaluation.reference`); the numbers must be identical. Then the whole evaluation,
file parsing included, from files on disk.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from datasets.base import Dataset, Sequence
from toolkit.evaluation import reference
from toolkit.evaluation.conventions import get_convention
from toolkit.io import atomic_write_text, format_boxes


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
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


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


def matmul_gflops(size: int = 2048, repeat: int = 5) -> float:
    """fp32 matrix-multiply throughput of this machine right now (median of ``repeat``)."""
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)
    torch.mm(a, b)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        torch.mm(a, b)
        times.append(time.perf_counter() - start)
    return 2 * size ** 3 / float(np.median(times)) / 1e9


def _median_ms(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times)) * 1000


def bench_enhancers(repeat: int = 5) -> int:
    """DarkLighter: raw vs flushed checkpoint, ms per patch and per frame, share of the matmul peak."""
    import torch

    from enhancers.darklighter import DarkLighter
    from enhancers.darklighter.model import MENet
    from enhancers.learned import load_weights

    flops_per_pixel = 2 * 74_592  # multiply-adds of ME-Net ×2, biases excluded
    try:
        enhancer = DarkLighter()
    except Exception as exc:
        print(f"darklighter: not runnable here ({exc})")
        return 1
    print(f"darklighter weights: {enhancer.weights} ({enhancer.flushed_weights} weights |w| < 1e-30 flushed)")
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    peak = matmul_gflops()
    print(f"fp32 matmul peak (torch.mm 2048²): {peak:.0f} GFLOP/s")

    raw = MENet().eval()
    load_weights(raw, enhancer.weights, flush_denormals=False)
    x = torch.rand(1, 3, 127, 127)
    with torch.inference_mode():
        t_raw = _median_ms(lambda: raw(x), 1)
        t_flushed = _median_ms(lambda: enhancer.model(x), repeat)
        same = torch.equal(raw(x)[0], enhancer.model(x)[0])
    print(f"127² raw checkpoint {t_raw:8.1f} ms   flushed {t_flushed:6.1f} ms   "
          f"ratio {t_raw / t_flushed:5.1f}x   bit-identical output: {same}")

    rng = np.random.default_rng(0)
    for h, w in ((127, 127), (255, 255), (287, 287), (540, 960)):
        image = rng.integers(0, 40, (h, w, 3), dtype=np.uint8)
        ms = _median_ms(lambda: enhancer(image), repeat)
        pixels = h * w if max(h, w) <= (enhancer.map_size or 10 ** 9) else None
        share = ""
        if pixels:
            gflops = pixels * flops_per_pixel / (ms / 1000) / 1e9
            share = f"  {gflops:6.0f} GFLOP/s = {gflops / peak * 100:4.0f} % of peak"
        label = f"{w}×{h}" + ("" if pixels else f" (maps at long side {enhancer.map_size})")
        print(f"  {label:<36} {ms:8.1f} ms{share}")
    return 0 if same else 1
