"""``toolkit export``: a learned enhancer's inference graph as an ONNX model."""

from __future__ import annotations

from pathlib import Path

from toolkit.commands import flags
from toolkit.core.errors import ToolkitError


def add_arguments(sub) -> None:
    p = sub.add_parser("export", formatter_class=flags.formatter, help="export DarkLighter, Zero-DCE or EnlightenGAN to ONNX",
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
    p.add_argument("--enhancer", required=True,
                   help="a learned enhancer: darklighter, zerodce, enlightengan (outputs 'enhanced' and 'latent', "
                        "static size only) or a plug-in's (`toolkit list enhancers` marks them [export]); "
                        "name.tag for named weights (darklighter.synthdark_s350)")
    p.add_argument("--format", choices=["onnx"], default="onnx", help="model format (default: %(default)s)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="ONNX file to write")
    p.add_argument("--enhancer-weights", type=Path, help="enhancer weights file (default: its tag's, see `toolkit list`)")
    p.add_argument("--size", type=flags.size_hw, default=(255, 255), metavar="HxW",
                   help="static input height and width (default: 255x255)")
    p.add_argument("--dynamic-size", action="store_true", help="symbolic batch, height and width")
    p.add_argument("--opset", type=int, default=17, help="ONNX opset (default: %(default)s)")
    p.set_defaults(func=run)


def run(args) -> int:
    from enhancers.export import export_onnx, output_names
    from toolkit.core.registry import ENHANCERS

    if not ENHANCERS.get(args.enhancer).extras.get("export"):
        exportable = [e.name for e in ENHANCERS if e.extras.get("export")]
        raise ToolkitError(f"enhancer {args.enhancer} has no network to export (exportable: {', '.join(exportable)})")
    enhancer = flags.plugin_spec("enhancer", args.enhancer, [],
                                 flags.weights_param("enhancer", args.enhancer, args.enhancer_weights)).build()
    path = export_onnx(enhancer, args.out, None if args.dynamic_size else args.size, args.opset)
    size = "dynamic batch×3×H×W" if args.dynamic_size else f"1×3×{args.size[0]}×{args.size[1]}"
    print(f"{path}: {path.stat().st_size / 1024:.0f} KiB, opset {args.opset}, input image {size}, outputs "
          f"{', '.join(output_names(enhancer))}; weights {enhancer.weights} ({enhancer.flushed_weights} weights "
          f"|w| < 1e-30 flushed, {enhancer.fast.macs_per_pixel:,} of {enhancer.fast.full_macs_per_pixel:,} MAC/px after pruning)")
    return 0
