"""``toolkit track``: one target through a video, camera or image folder, with latency per stage."""

from __future__ import annotations

from pathlib import Path

from toolkit.commands import flags


def add_arguments(sub) -> None:
    p = sub.add_parser("track", formatter_class=flags.formatter,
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
    p.add_argument("--tracker", required=True, help="tracker name, or name.tag (nanotrack.opencv), see `toolkit list`")
    p.add_argument("--enhancer", default="identity",
                   help="enhancer name, or name.tag (darklighter.synthdark_s350) (default: %(default)s)")
    p.add_argument("--init", required=True, metavar="x,y,w,h", help="the target's box on the start frame")
    p.add_argument("--start", type=int, default=0, help="0-based index of the frame to initialise on (default: 0)")
    p.add_argument("--out", type=Path, help="output folder (default: runs/track/<video>_<tracker>_<enhancer>)")
    p.add_argument("--show", action="store_true", help="show the annotated frames in a window (needs a display)")
    p.add_argument("--no-video", action="store_true",
                   help="write no annotated.mp4 (and draw nothing unless --show): the onboard setting, whose "
                        "effective FPS is then the pipeline's")
    p.add_argument("--max-latency-ms", type=float, metavar="L",
                   help="live sources only: drop frames older than L ms, always processing the newest; also the "
                        "budget the summary checks (default budget: 33 ms)")
    flags.add_plugin_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from toolkit.core.signals import stop_on_signals
    from toolkit.run import RunSpec
    from toolkit.apps.track import parse_box, track_video

    init_box = parse_box(args.init)
    spec = RunSpec(tracker=flags.tracker_spec(args, args.tracker), enhancer=flags.enhancer_spec(args, args.enhancer),
                   mode=args.mode, roi_scale=args.roi_scale, roi_feather=args.roi_feather)
    stem = f"camera{args.video.strip()}" if args.video.strip().isdigit() else (Path(args.video).stem or "video")
    out = args.out if args.out is not None else flags.DEFAULT_RESULTS / "track" / f"{stem}_{args.tracker}_{args.enhancer}"
    # Ctrl-C, SIGTERM, SIGHUP: between frames; a stopped track keeps nothing (the CLI's one line)
    with stop_on_signals(f"nothing half-written is left in {out}"):
        summary = track_video(args.video, spec, init_box, out, start=args.start, show=args.show,
                              max_latency_ms=args.max_latency_ms, video_out=not args.no_video)
    for line in summary.lines():
        print(line)
    print(f"outputs: {out}/boxes.txt, latency.csv" + ("" if args.no_video else ", annotated.mp4"))
    return 0
