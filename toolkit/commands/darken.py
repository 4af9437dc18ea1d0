"""``toolkit darken``: a night version of a normal-light dataset through the camera model."""

from __future__ import annotations

from pathlib import Path

from toolkit.commands import flags


def add_arguments(sub) -> None:
    p = sub.add_parser("darken", formatter_class=flags.formatter, help="write a night version of a normal-light dataset",
                       description="Render every sequence of a normal-light dataset through the project's night "
                                   "camera model (linear-light exposure drop, street-lamp pools, orange cast, shot "
                                   "and read noise, 8-bit quantisation, JPEG) into OUT in the data_seq/ + anno/ "
                                   "layout, with the same ground truth, attributes.json and darken.json (all "
                                   "parameters). Deterministic for a seed; an interrupted run resumes. Load the "
                                   "result with --dataset uavdark135 --root OUT.")
    p.add_argument("--dataset", required=True, help="source dataset name, see `toolkit list datasets`")
    p.add_argument("--root", type=Path, help="source dataset root")
    p.add_argument("--out", type=Path, required=True, help="output folder (must differ from --root)")
    p.add_argument("--sequences", type=flags.csv_list, metavar="a,b", help="only these sequences")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--exposure", type=flags.float_pair, default=(7.0, 13.0), metavar="LO,HI",
                   help="range of the per-sequence mean brightness (grey levels 0-255) the camera's "
                        "auto-exposure settles on; real UAVDark135 frames: 7-12 (default: 7,13)")
    p.add_argument("--iv", action="store_true",
                   help="illumination variation: the light changes by 2.5-4x during each sequence (flags IV)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from datasets.darken import darken_dataset

    dataset = flags.load_dataset(args.dataset, args.root).select(args.sequences)
    out = darken_dataset(dataset, args.out, seed=args.seed, exposure=args.exposure, iv=args.iv,
                         progress=not args.no_progress)
    print(f"{len(dataset)} sequences written to {out} (load with --dataset uavdark135 --root {out})")
    return 0
