"""LIME's benchmarks: its entry in ``toolkit bench enhancers`` (:func:`print_bench`, declared with the enhancer
in :mod:`enhancers.lime`), one line that puts its speed beside the learned enhancers' and its 287² patch on
shared cores; and ``toolkit bench lime`` (:func:`bench_solver`), its solver against the direct sparse
solve and the Python-loop port, with the solver's relative error."""

from __future__ import annotations

import numpy as np

from enhancers.bench_helpers import dark_images, print_shared_cores
from toolkit.core.paths import SHARED_DATA
from toolkit.core.timing import best_ms, best_seconds

#: a real night frame (UAVDark135 person11, 1280×720), when ../shared has it
NIGHT_FRAME = SHARED_DATA / "uavdark135_person11" / "00001.jpg"


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print ms for a 287² patch and a 960×540 night frame, uint8 to uint8, best of 2 × ``repeat``
    (it is fast enough to afford it), on numba's current threads; with a count above 1 in ``threads``,
    the patch on shared cores too. Its accuracy is checked by ``toolkit bench lime``: always True here."""
    import cv2
    import numba

    from enhancers.lime.enhancer import LIME

    lime = LIME()
    if NIGHT_FRAME.is_file():  # a native-resolution crop of the night frame, and the frame downscaled
        full = cv2.imread(str(NIGHT_FRAME))
        patch, source = np.ascontiguousarray(full[400:687, 800:1087]), "UAVDark135 person11"
        frame = cv2.resize(full, (960, 540), interpolation=cv2.INTER_AREA)
    else:
        patch, source = dark_images()[(287, 287)], "random patch"
        frame = cv2.resize(patch, (960, 540))
    print(f"lime ({numba.get_num_threads()} numba threads, {source}): 287² "
          f"{best_ms(lambda: lime(patch), 2 * repeat):.1f} ms   "
          f"960×540 frame {best_ms(lambda: lime(frame), 2 * repeat):.1f} ms   "
          f"(solver vs direct and loop port: toolkit bench lime)")
    print_shared_cores("lime", lime, patch, threads)
    return True


def _numba_layer_started() -> bool:
    import numba

    try:
        numba.threading_layer()
        return True
    except ValueError:  # no parallel region has run yet in this process
        return False


def bench_solver(repeat: int = 5) -> int:
    """LIME's illumination refinement: the public port's Python-loop assembly vs the direct sparse
    reference vs the default multigrid solver (best of ``repeat``), and the multigrid's relative
    error ‖t − t_ref‖/‖t_ref‖ against the reference (must be ≤ 1e-3)."""
    import os

    import cv2
    import numba

    from enhancers.lime import measure
    from enhancers.lime.enhancer import LIME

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
    t_loop_asm = best_seconds(measure.timed_assembly(problem, "loop port"), max(1, repeat // 2), warm_up=False)
    t_loop = best_seconds(measure.timed_refinement(problem, "loop port"), max(1, repeat // 2), warm_up=False)
    t_vec_asm = best_seconds(measure.timed_assembly(problem, "vectorised"), repeat, warm_up=False)
    t_direct = best_seconds(measure.timed_refinement(problem, "reference"), max(1, repeat // 2), warm_up=False)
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
        t_fast = best_seconds(measure.timed_refinement(problem, "multigrid"), 2 * repeat, warm_up=False)
        t_frame = best_seconds(lambda: enhancer(bgr), 2 * repeat, warm_up=False)
        one = ""
        if threads > 1:  # the same solve on one thread (as in the runner's worker processes)
            numba.set_num_threads(1)
            try:
                one_thread = best_seconds(lambda: enhancer(bgr), 2 * repeat, warm_up=False)
                one = f"   frame on 1 thread {one_thread * 1000:6.1f} ms"
            finally:
                numba.set_num_threads(threads)
        ratio = (f"   {t_loop / t_fast:5.1f}x faster than the loop port, {t_direct / t_fast:4.1f}x than the "
                 f"reference" if label == "255×255" else "")
        print(f"    {label:<14} refine {t_fast * 1000:7.1f} ms   frame {t_frame * 1000:7.1f} ms   "
              f"{accuracy.iterations:2d} iterations   rel. error {accuracy.relative_error:.1e} "
              f"(guaranteed ≤ {accuracy.guaranteed:.1e})"
              f"{one}{ratio}")
    print_shared_cores("lime", enhancer, cv2.resize(day, (287, 287), interpolation=cv2.INTER_AREA), (1, 2))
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
