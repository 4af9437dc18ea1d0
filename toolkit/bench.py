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
from toolkit.core.paths import SHARED_DATA, SHARED_REFERENCE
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


def _best_ms(fn, repeat: int) -> float:
    """Best of ``repeat`` after one warm-up call: on a shared machine the minimum is the stable figure."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best * 1000


def _max_map_diff(a, b, image: np.ndarray) -> float:
    """Largest |difference| between the maps of two enhancers for ``image`` at full resolution."""
    import torch

    from enhancers.learned import to_network_input

    x = to_network_input(image)
    with torch.inference_mode():
        return max(float((p - q).abs().max()) for p, q in zip(a.maps(x), b.maps(x)))


def bench_enhancers(repeat: int = 5, threads: tuple = (1, 2)) -> int:
    """DarkLighter (and Zero-DCE at 287²): plain module vs the pruned, fused fast path, raw vs flushed
    checkpoint; ms per patch (uint8 in, uint8 out) at 127², 255², 287² and per 960×540 frame with
    bounded maps, at 1 and 2 threads, each against the fp32 matmul peak measured at that thread count
    in this run. The share of peak counts the faithful network's 2 × 74.6 K FLOP per pixel (biases
    excluded), so pruning shows as a higher share. Fails if the fast maps differ by more than 1e-5."""
    import os

    import numba
    import torch

    from enhancers.darklighter import DarkLighter
    from enhancers.darklighter.model import MENet
    from toolkit.core.weights import load_weights
    from enhancers.zerodce import ZeroDCE

    flops_per_pixel = 2 * 74_592  # multiply-adds of ME-Net ×2, biases excluded
    try:
        fast, plain = DarkLighter(), DarkLighter(fast=False)
    except Exception as exc:
        print(f"darklighter: not runnable here ({exc})")
        return 1
    saved_threads = torch.get_num_threads()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"darklighter weights: {fast.weights} ({fast.flushed_weights} weights |w| < 1e-30 flushed)")
    print(f"torch {torch.__version__}, oneDNN fast path: {fast.fast.oneDNN}; {os.cpu_count()} CPUs, "
          f"load average {load:.2f}; best of {repeat}")
    f = fast.fast
    print(f"pruned channels kept (conv1–5, heads): {[f.live[k] for k in f.live if k != 'x']} of "
          f"{[f.widths[k] for k in f.widths if k != 'x']}; {f.macs_per_pixel} of {f.full_macs_per_pixel} MAC "
          f"per pixel; constant (positive-bias) dead channels kept: {f.constant_kept}")

    raw = MENet().eval()
    load_weights(raw, fast.weights, flush_denormals=False)
    x = torch.rand(1, 3, 127, 127)
    with torch.inference_mode():
        t_raw = _best_ms(lambda: raw(x), 1)
        t_flushed = _best_ms(lambda: plain.model(x), repeat)
        same = torch.equal(raw(x)[0], plain.model(x)[0])
    print(f"127² plain module, {saved_threads} threads: raw checkpoint {t_raw:8.1f} ms   flushed {t_flushed:6.1f} ms   "
          f"ratio {t_raw / t_flushed:5.1f}x   bit-identical output: {same}")

    rng = np.random.default_rng(0)
    sizes = ((127, 127), (255, 255), (287, 287), (540, 960))
    images = {hw: rng.integers(0, 40, (*hw, 3), dtype=np.uint8) for hw in sizes}
    worst = max(_max_map_diff(plain, fast, images[hw]) for hw in sizes[:3])
    saved_numba = numba.get_num_threads()
    for n in threads:
        torch.set_num_threads(n)
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))  # the frame path's fused steps
        peak = matmul_gflops()
        print(f"{n} thread{'s' if n > 1 else ''}: fp32 matmul peak (torch.mm 2048²) {peak:.0f} GFLOP/s; "
              f"load average {os.getloadavg()[0]:.2f}")
        for h, w in sizes:
            image = images[(h, w)]
            t_plain = _best_ms(lambda: plain(image), repeat)
            t_fast = _best_ms(lambda: fast(image), repeat)
            bounded = max(h, w) > (fast.map_size or 10 ** 9)
            label = f"{w}×{h}" + (f" (maps ≤ {fast.map_size} px)" if bounded else "")
            line = f"  {label:<34} plain {t_plain:7.1f} ms   fast {t_fast:7.1f} ms   {t_plain / t_fast:4.2f}x"
            if not bounded:
                share = [h * w * flops_per_pixel / (t / 1000) / 1e9 / peak * 100 for t in (t_plain, t_fast)]
                line += f"   of peak: plain {share[0]:4.0f} %, fast {share[1]:4.0f} %"
            else:  # the fast path upsamples inside the steps; against materialised upsampled maps:
                t_unfused = _best_ms(lambda: fast.enhance(image, fuse=False), repeat)
                line += f"   (fast, maps upsampled first: {t_unfused:.1f} ms)"
            print(line)
    torch.set_num_threads(saved_threads)
    numba.set_num_threads(saved_numba)
    print(f"  max |fast − plain| over the E/N maps at 127², 255², 287²: {worst:.1e} (limit 1e-5)")

    zfast, zplain = ZeroDCE(), ZeroDCE(fast=False)
    image = images[(287, 287)]
    zdiff = _max_map_diff(zplain, zfast, image)
    print(f"zerodce 287², {saved_threads} threads: plain {_best_ms(lambda: zplain(image), repeat):.1f} ms   "
          f"fast {_best_ms(lambda: zfast(image), repeat):.1f} ms   max |fast − plain| {zdiff:.1e}; "
          f"{zfast.fast.macs_per_pixel} of {zfast.fast.full_macs_per_pixel} MAC per pixel")
    _lime_line(images[(287, 287)], repeat)
    egan_ok = _enlightengan_lines(threads)
    return 0 if same and worst <= 1e-5 and zdiff <= 1e-5 and egan_ok else 1


def _enlightengan_weights() -> str | None:
    """The user's EnlightenGAN weights, else the reference's random-BN stand-in weights made once in
    the cache by ../shared/reference/enlightengan/make_weights.py (speed does not depend on values)."""
    import os
    import subprocess
    import sys

    from enhancers.enlightengan import EnlightenGAN
    from toolkit.core.cache import cache_dir

    found = EnlightenGAN.default_weights()
    script = SHARED_REFERENCE / "enlightengan" / "make_weights.py"
    if found or not script.is_file():
        return found
    path = cache_dir("enlightengan") / "standin_bnrandom_200_net_G_A.pth"
    if not path.is_file():
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        subprocess.run([sys.executable, str(script), str(tmp), "--bn", "random"], check=True, capture_output=True)
        os.replace(tmp, path)  # atomic: the file appears whole or not at all
    return str(path)


def _enlightengan_lines(threads: tuple, repeat: int = 2) -> bool:
    """EnlightenGAN's generator (250,080 MAC per padded pixel): plain module vs the oneDNN fast path at
    287² and 960×540 per thread count against that count's fp32 matmul peak, then the plain module on
    a 1280×720 frame. Full resolution (map_size off). False if fast and plain differ by > 2e-5."""
    import os

    import torch

    from enhancers.enlightengan import EnlightenGAN
    from enhancers.enlightengan.model import MACS_PER_PIXEL, attention_map, pads

    weights = _enlightengan_weights()
    if weights is None:
        print("enlightengan: no weights and no stand-in generator found; skipped")
        return True
    fast, plain = EnlightenGAN(weights=weights, map_size=None), EnlightenGAN(weights=weights, map_size=None, fast=False)
    if fast.fast is None:
        print("enlightengan: no oneDNN fast path here; skipped")
        return True
    print(f"enlightengan weights: {weights}; {MACS_PER_PIXEL:,} MAC per padded pixel; best of {repeat}")
    rng = np.random.default_rng(0)
    saved_threads = torch.get_num_threads()
    worst = 0.0
    for n in threads:
        torch.set_num_threads(n)
        peak = matmul_gflops()
        print(f"  {n} thread{'s' if n > 1 else ''}: fp32 matmul peak {peak:.0f} GFLOP/s; load average {os.getloadavg()[0]:.2f}")
        for h, w in ((287, 287), (540, 960)):
            x = torch.from_numpy(rng.uniform(-1, -0.7, (1, 3, h, w)).astype(np.float32))
            a = attention_map(x)
            t_plain = _best_ms(lambda: plain.generator(x, a), repeat if h < 500 else 1)
            t_fast = _best_ms(lambda: fast.generator(x, a), repeat)
            worst = max(worst, float((plain.generator(x, a)[0] - fast.generator(x, a)[0]).abs().max()))
            gflop = 2 * MACS_PER_PIXEL * (h + sum(pads(h))) * (w + sum(pads(w))) / 1e9
            share = [gflop / (t / 1000) / peak * 100 for t in (t_plain, t_fast)]
            print(f"    {w}×{h}  plain {t_plain:8.1f} ms   fast {t_fast:8.1f} ms   {t_plain / t_fast:4.2f}x   "
                  f"of peak: plain {share[0]:4.0f} %, fast {share[1]:4.0f} %   ({gflop / 2:.1f} GMAC)")
    torch.set_num_threads(saved_threads)
    x = torch.from_numpy(rng.uniform(-1, -0.7, (1, 3, 720, 1280)).astype(np.float32))
    a = attention_map(x)
    start = time.perf_counter()
    plain.generator(x, a)  # one run: tens of seconds per frame in the authors' own code here
    t_hd = (time.perf_counter() - start) * 1000
    print(f"  1280×720 plain module, {saved_threads} threads: {t_hd / 1000:.1f} s per frame (230 GMAC); "
          f"max |fast − plain| above {worst:.1e} (limit 2e-5: each is ~1e-5 of float64)")
    return worst <= 2e-5


def _lime_line(patch, repeat: int) -> None:
    """LIME beside the learned enhancers: a 287² patch and a 960×540 night frame, uint8 to uint8."""
    import cv2
    import numba

    from enhancers.lime import LIME

    night = SHARED_DATA / "uavdark135_person11" / "00001.jpg"
    lime, source = LIME(), "random patch"
    if night.is_file():  # a real night frame (UAVDark135 person11, 1280×720) and a native-resolution crop
        full = cv2.imread(str(night))
        patch, source = np.ascontiguousarray(full[400:687, 800:1087]), "UAVDark135 person11"
        frame = cv2.resize(full, (960, 540), interpolation=cv2.INTER_AREA)
    else:
        frame = cv2.resize(patch, (960, 540))
    print(f"lime ({numba.get_num_threads()} numba threads, {source}): 287² "
          f"{_best_ms(lambda: lime(patch), 2 * repeat):.1f} ms   "
          f"960×540 frame {_best_ms(lambda: lime(frame), 2 * repeat):.1f} ms   "
          f"(solver vs direct and loop port: toolkit bench lime)")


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
