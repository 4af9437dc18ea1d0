"""``toolkit run``: every tracker × enhancer on every sequence of a dataset (one-pass evaluation)."""

from __future__ import annotations

import sys

from toolkit.commands import flags
from toolkit.core.errors import ToolkitError


def add_arguments(sub) -> None:
    p = sub.add_parser("run", formatter_class=flags.formatter,
                       help="run trackers × enhancers on a dataset (one-pass evaluation protocol)",
                       description="Run every tracker × enhancer combination on every sequence. Results go to "
                                   "RESULTS/<dataset>/<tracker>_<enhancer>/<seq>.txt (x,y,w,h per frame) and "
                                   "<seq>_time.txt (enhancer and tracker seconds per frame). Finished sequences "
                                   "are skipped when a run is repeated; --force re-runs them.")
    flags.add_run_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from toolkit.core.signals import stop_on_signals
    from toolkit.run import JobsFailed, LocalExecutor
    from toolkit.run import run as run_specs

    if args.workers is not None and args.workers < 1:
        raise ToolkitError("--workers must be at least 1")
    if args.executor == "ray":
        from toolkit.run.ray import RayExecutor

        executor = RayExecutor(address=args.ray_address, num_cpus=args.workers, cpus_per_job=args.cpus_per_job,
                               gpus_per_job=args.gpus_per_job, max_retries=args.max_retries)
    else:
        given = flags.ray_flags_given(args)
        if given:
            raise ToolkitError(f"{', '.join(given)} only appl{'ies' if len(given) == 1 else 'y'} to --executor ray")
        executor = LocalExecutor(args.workers or 1)
    specs = flags.specs_from_args(args)
    dataset = flags.load_dataset(args.dataset, args.root, args.dataset_seed).select(args.sequences)
    try:
        # Ctrl-C, SIGTERM, SIGHUP: between frames, workers stopped, nothing partial left (the CLI's one line)
        with stop_on_signals("finished sequences are kept; run again to resume"):
            folders = run_specs(dataset, specs, args.results, force=args.force, progress=not args.no_progress,
                                executor=executor)
    except JobsFailed as failed:
        for name, folder in failed.folders.items():
            print(f"{name}: {folder}")
        print(failed.summary.line())
        print(f"toolkit: {failed.summary.failed} job(s) failed (finished ones are kept; run again to retry them):",
              file=sys.stderr)
        for failure in failed.summary.failures:
            print(f"  {failure}", file=sys.stderr)
        return 1
    for name, folder in folders.items():
        print(f"{name}: {folder}")
    print(folders.summary.line())
    return 0
