"""LIME's entry in ``toolkit bench enhancers`` (declared in its row of :mod:`enhancers`): one line
that puts its speed beside the learned enhancers', and its 287² patch on shared cores. Its solver's
own benchmark, against the direct sparse solve and the Python-loop port, is ``toolkit bench lime``."""

from __future__ import annotations

import numpy as np

from enhancers.bench_helpers import dark_images, print_shared_cores
from toolkit.core.paths import SHARED_DATA
from toolkit.core.timing import best_ms

#: a real night frame (UAVDark135 person11, 1280×720), when ../shared has it
NIGHT_FRAME = SHARED_DATA / "uavdark135_person11" / "00001.jpg"


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print ms for a 287² patch and a 960×540 night frame, uint8 to uint8, best of 2 × ``repeat``
    (it is fast enough to afford it), on numba's current threads; with a count above 1 in ``threads``,
    the patch on shared cores too. Its accuracy is checked by ``toolkit bench lime``: always True here."""
    import cv2
    import numba

    from enhancers.lime import LIME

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
