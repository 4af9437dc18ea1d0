"""``toolkit enhance``: image files through any enhancer, written as lossless PNGs."""

from __future__ import annotations

import os
from pathlib import Path

from toolkit.commands import flags
from toolkit.core.errors import ToolkitError
from toolkit.core.memory import MEMORY_VARIABLE, describe_bound


def add_arguments(sub) -> None:
    p = sub.add_parser("enhance", formatter_class=flags.formatter, help="enhance images with any registered enhancer",
                       description="Enhance image files (or every image in the given folders) and write each "
                                   "as a lossless PNG of the same size, OUT/<input stem>.png. Memory: each enhancer "
                                   "states its measured peak bytes per pixel (e.g. "
                                   "darklighter 670, zerodce 870, enlightengan 1151 at full resolution: 1.3, 1.7 and "
                                   "2.2 GiB for a 1920×1080 frame) and refuses an image whose need exceeds "
                                   "--memory-limit, in one line, before computing; lime also refuses images over "
                                   "16 M pixels.")
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="image files or folders")
    p.add_argument("--enhancer", required=True,
                   help="enhancer name, or name.tag for named weights (zerodce.synthdark_s350), see `toolkit list enhancers`")
    p.add_argument("--enhancer-weights", type=Path, help="enhancer weights file, instead of its tag's")
    p.add_argument("--backend", choices=["torch", "onnxruntime"], default="torch",
                   help="learned enhancers: who estimates the maps (default: %(default)s)")
    p.add_argument("--map-size", type=flags.map_size_arg, metavar="N",
                   help="learned enhancers: estimate the maps on a copy whose long side is N px and upsample "
                        "them (0 = full resolution; default: 0 here, which reproduces the authors' code at any "
                        "size; `run` and `track` default to the enhancer's bounded tracking size)")
    p.add_argument("--memory-limit", type=float, metavar="GIB",
                   help=f"the most one image may need, in GiB (default: ${MEMORY_VARIABLE}, else "
                        f"{describe_bound().replace('%', '%%')})")
    flags.add_param_arguments(p, tracker=False)
    p.add_argument("--out", type=Path, required=True, help="output folder (must not be an input folder)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    import cv2
    from tqdm import tqdm

    from datasets.base import list_images, read_image
    from toolkit.core.io import atomic_write_bytes
    from toolkit.core.signals import safe_point, signals_held, stop_on_signals

    if args.memory_limit is not None:
        if not 0 < args.memory_limit < float("inf"):
            raise ToolkitError(f"--memory-limit must be a positive number of GiB, got {args.memory_limit}")
        os.environ[MEMORY_VARIABLE] = repr(args.memory_limit)  # the enhancers read the bound from there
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
    given = {**flags.enhancer_params(args.enhancer, args.enhancer_weights, args.backend, "--backend"),
             **flags.map_size_param(args.enhancer, 0 if args.map_size is None else args.map_size,
                                    explicit=args.map_size is not None)}
    # Ctrl-C, SIGTERM, SIGHUP: after the image in hand is written whole (the CLI's one line)
    with stop_on_signals(f"the images written to {args.out} are whole; the others were not written"):
        enhancer = flags.plugin_spec("enhancer", args.enhancer, args.enhancer_param, given).build()
        with signals_held():
            for path in tqdm(files, desc=args.enhancer, unit="image", disable=True if args.no_progress else None):
                ok, png = cv2.imencode(".png", enhancer(read_image(path)))
                if not ok:
                    raise ToolkitError("PNG encoding failed", path)
                atomic_write_bytes(args.out / f"{path.stem}.png", png.tobytes())
                safe_point()
    print(f"{len(files)} images written to {args.out}")
    return 0
