"""Argument types, defaults and flag groups the commands share, and turning flags into plug-in
parameters: each default lives here once."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Optional

from toolkit.core.errors import ToolkitError

DEFAULT_DATASET = "synthdark"
DEFAULT_RESULTS = Path("runs")


def csv_list(value: str) -> list[str]:
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return items


def size_hw(value: str) -> tuple[int, int]:
    parts = value.lower().replace(",", "x").split("x")
    try:
        height, width = (int(parts[0]), int(parts[-1])) if len(parts) in (1, 2) else (0, 0)
    except ValueError:
        height = width = 0
    if height < 1 or width < 1:
        raise argparse.ArgumentTypeError(f"expected HxW or N with positive integers, got {value!r}")
    return height, width


def float_pair(value: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO,HI (two numbers), got {value!r}") from None
    return low, high


def tolerance(value: str) -> float:
    """``--tol``: a finite number >= 0 (NaN would fail every value, inf or a negative pass or fail all)."""
    try:
        tol = float(value)
    except ValueError:
        tol = math.nan
    if not (math.isfinite(tol) and tol >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {value!r}")
    return tol


def _whole_number(value: str, expected: str) -> int:
    """``value`` as an integer >= 0, else argparse's one-line error saying what was ``expected``."""
    try:
        number = int(value)
    except ValueError:
        number = -1
    if number < 0:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {value!r}")
    return number


def count(value: str) -> int:
    """An integer >= 0."""
    return _whole_number(value, "an integer >= 0")


def map_size_arg(value: str) -> int:
    return _whole_number(value, "a size in pixels >= 0 (0 = full resolution)")


MAP_SIZE_TRACKING_HELP = ("learned enhancers (darklighter, zerodce: their maps; enlightengan: its residual): "
                          "run the network on a copy whose long side is N px when the image is larger, and "
                          "upsample; 0 = full resolution, as the authors' code (default: the enhancer's tracking "
                          "size, 320 px, see `toolkit list`)")


def formatter(prog):
    return argparse.RawDescriptionHelpFormatter(prog, max_help_position=32)


RAY_DEFAULTS = {"cpus_per_job": 1.0, "gpus_per_job": 0.0, "max_retries": 3}


def add_dataset_arguments(p: argparse.ArgumentParser,
                          root_help: str = "dataset root folder (required for real benchmarks)") -> None:
    """--dataset, --root and --dataset-seed (run, eval)."""
    p.add_argument("--dataset", default=DEFAULT_DATASET,
                   help="dataset name, see `toolkit list datasets` (default: %(default)s, which needs no data)")
    p.add_argument("--root", type=Path, help=root_help)
    p.add_argument("--dataset-seed", type=int, metavar="N",
                   help="generated datasets (synthdark, synthdark_day): the scenes of seed N, rendered into "
                        "their own cache folder (default: the seed a --root records, else 0)")


def add_plugin_arguments(p: argparse.ArgumentParser) -> None:
    """Where the enhancer acts and the plug-ins' weights and backends (run, track)."""
    p.add_argument("--mode", choices=["patch", "roi", "frame"],
                   help="where the enhancer acts: the tracker's own crops (patch), a window of 4·sqrt(w·h) "
                        "around the previous box (roi), or the whole frame; default: patch if the tracker "
                        "supports it, else roi")
    p.add_argument("--roi-scale", type=float, default=4.0, metavar="K",
                   help="roi mode: window side K·sqrt(w·h) (default: %(default)s)")
    p.add_argument("--roi-feather", type=float, default=0.0, metavar="F",
                   help="roi mode: fade the enhanced window into the frame over F × its side at each inner "
                        "edge, 0-0.5 (default: %(default)s, a hard edge)")
    p.add_argument("--tracker-weights", type=Path,
                   help="tracker weights: a file, or a folder for nanotrack (its two ONNX files)")
    p.add_argument("--enhancer-weights", type=Path,
                   help="enhancer weights file, instead of a tag's (darklighter.synthdark_s350; `toolkit list` "
                        "shows the tags)")
    p.add_argument("--enhancer-backend", choices=["torch", "onnxruntime"], default="torch",
                   help="learned enhancers: who estimates the maps (default: %(default)s)")
    p.add_argument("--map-size", type=map_size_arg, metavar="N", help=MAP_SIZE_TRACKING_HELP)
    add_param_arguments(p, tracker=True)


def param_pair(value: str) -> tuple[str, object]:
    """``KEY=VALUE`` of ``--tracker-param`` / ``--enhancer-param``: VALUE read as JSON (numbers, true,
    false, null, quoted strings), else as a plain string (``preset=opencv``)."""
    import json

    key, sep, text = value.partition("=")
    if not sep or not key.strip().isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with KEY a parameter name, got {value!r}")
    try:
        parsed = json.loads(text)
    except ValueError:
        parsed = text
    return key.strip(), parsed


def add_param_arguments(p: argparse.ArgumentParser, tracker: bool) -> None:
    """Any constructor parameter of the plug-ins, without code (pytracking's parameter sets)."""
    if tracker:
        p.add_argument("--tracker-param", type=param_pair, action="append", default=[], metavar="K=V",
                       help="pass a parameter to the tracker, e.g. preset=opencv for nanotrack (repeatable; a "
                            "name the tracker does not take is an error)")
    p.add_argument("--enhancer-param", type=param_pair, action="append", default=[], metavar="K=V",
                   help="pass a parameter to the enhancer, e.g. strategy=2 or solver=direct for lime "
                        "(repeatable; recorded in run.json)")


def plugin_spec(kind: str, name: str, pairs: list, given: dict):
    """The :class:`~toolkit.core.plugin_spec.PluginSpec` of ``name`` with ``given`` (from the dedicated
    flags) and the ``--<kind>-param`` ``pairs``, validated before the command writes anything."""
    from toolkit.core.plugin_spec import PluginSpec

    return PluginSpec.from_command_line(kind, name, pairs, given)


def tracker_spec(args, name: str):
    """The tracker ``name`` as ``run`` and ``track`` read it: --tracker-weights, --tracker-param."""
    return plugin_spec("tracker", name, args.tracker_param, weights_param("tracker", name, args.tracker_weights))


def enhancer_spec(args, name: str, explicit_map_size: bool = True):
    """The enhancer ``name`` as ``run`` and ``track`` read it: --enhancer-weights, --enhancer-backend,
    --map-size, --enhancer-param (``explicit_map_size``: an enhancer without maps refuses --map-size)."""
    return plugin_spec("enhancer", name, args.enhancer_param, {
        **enhancer_params(name, args.enhancer_weights, args.enhancer_backend, "--enhancer-backend"),
        **map_size_param(name, args.map_size, explicit=explicit_map_size)})


def add_ray_arguments(p: argparse.ArgumentParser) -> None:
    ray = p.add_argument_group("running on Ray (pip install \".[ray]\")")
    ray.add_argument("--executor", choices=["local", "ray"], default="local",
                     help="local: this machine's processes (default); ray: one Ray task per tracker × enhancer × "
                          "sequence job, results written here")
    ray.add_argument("--ray-address", metavar="ADDRESS",
                     help="join this Ray cluster (auto, HOST:PORT or ray://HOST:PORT), or local: start an "
                          "instance for the run (default: $RAY_ADDRESS if set, as under `ray job submit`, else local)")
    ray.add_argument("--cpus-per-job", type=float, default=RAY_DEFAULTS["cpus_per_job"], metavar="N",
                     help="CPUs each task reserves, and its thread count (default: %(default)g)")
    ray.add_argument("--gpus-per-job", type=float, default=RAY_DEFAULTS["gpus_per_job"], metavar="F",
                     help="GPUs (fractions allowed) each task reserves; learned plug-ins then run on cuda "
                          "(default: %(default)g)")
    ray.add_argument("--max-retries", type=int, default=RAY_DEFAULTS["max_retries"], metavar="N",
                     help="times a task is retried when its worker process dies (default: %(default)s)")


def ray_flags_given(args) -> list[str]:
    """The Ray-only flags given with another value than their default (an error without --executor ray)."""
    given = ["--ray-address"] if args.ray_address is not None else []
    return given + [f"--{key.replace('_', '-')}" for key, default in RAY_DEFAULTS.items()
                    if getattr(args, key) != default]


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tracker", type=csv_list, required=True, metavar="T[,T...]",
                   help="tracker name(s), or name.tag (nanotrack.opencv), see `toolkit list`")
    p.add_argument("--enhancer", type=csv_list, default=["identity"], metavar="E[,E...]",
                   help="enhancer name(s), or name.tag for named weights (darklighter.synthdark_s350; a bare "
                        "name is its default tag) (default: identity)")
    add_dataset_arguments(p)
    p.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="result folder (default: %(default)s)")
    p.add_argument("--sequences", type=csv_list, metavar="a,b", help="only these sequences")
    p.add_argument("--workers", type=int, help="local: parallel processes, one sequence each (default: 1); "
                                               "ray: CPUs of the local Ray instance (default: all)")
    add_plugin_arguments(p)
    p.add_argument("--name", help="run folder name, one component under RESULTS/<dataset>/ (default: "
                                  "<tracker>_<enhancer>; one combination only)")
    p.add_argument("--force", action="store_true",
                   help="re-run sequences that already have results; a run folder holding results of another "
                        "configuration (recorded in its run.json) is emptied first, instead of refused")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_ray_arguments(p)


def load_dataset(name: str, root: Optional[Path], seed: Optional[int] = None):
    from toolkit.core.registry import create_dataset

    params = {} if root is None else {"root": root}
    if seed is not None:
        if not accepts("dataset", name, "seed"):
            raise ToolkitError(f"dataset {name} is not generated from a seed: --dataset-seed does not apply")
        params["seed"] = seed
    return create_dataset(name, **params)


def accepts(kind: str, name: str, param: str) -> bool:
    from toolkit.core.registry import accepts_parameter

    return accepts_parameter(kind, name, param, unreadable=True)  # pass it and let the factory decide


def weights_param(kind: str, name: str, path: Optional[Path]) -> dict:
    if path is None:
        return {}
    if not path.exists():  # a file, or a folder for plug-ins whose weights are several files (nanotrack)
        raise ToolkitError(f"{kind} weights not found", path)
    if not accepts(kind, name, "weights"):
        raise ToolkitError(f"{kind} {name} has no learned weights: --{kind}-weights does not apply")
    from toolkit.core.registry import registry_of

    if "weights" in registry_of(kind).tag_params(name):  # two choices of weights: which one was meant?
        raise ToolkitError(f"{kind} {name} names its weights by its tag: give the tag or a weights file, not both")
    return {"weights": str(path)}


def weights_file_or_tag(value: Optional[Path]) -> Optional[str]:
    """A weights file given by its path or by an enhancer's tag (``--init darklighter.authors``): a
    value that is no file here but a known ``name.tag`` stands for that tag's weights file."""
    if value is None:
        return None
    from toolkit.core.registry import ENHANCERS, split_tag

    text = str(value)
    if not value.exists() and split_tag(text)[1] is not None and text in ENHANCERS:
        weights = ENHANCERS.arguments(text).get("weights")  # a tag whose file is missing: a one-line error
        if weights is not None:
            return str(weights)
    return text


def enhancer_params(name: str, weights: Optional[Path], backend: Optional[str], flag: str) -> dict:
    """Keyword parameters for enhancer ``name`` from the weights and backend options."""
    params = weights_param("enhancer", name, weights)
    if backend is not None and backend != "torch":
        if not accepts("enhancer", name, "backend"):
            raise ToolkitError(f"enhancer {name} has no exported model: {flag} applies to darklighter and zerodce")
        params["backend"] = backend
    return params


def map_size_param(name: str, size: Optional[int], explicit: bool = True) -> dict:
    """``map_size`` for enhancer ``name`` from ``--map-size`` (0 = full resolution, None = its default).
    ``explicit``: the user gave the flag, so an enhancer without maps is an error, not ignored."""
    if size is None:
        return {}
    from toolkit.core.registry import accepts_parameter

    if accepts_parameter("enhancer", name, "map_size", unreadable=False):
        return {"map_size": size or None}
    if explicit:
        raise ToolkitError(f"enhancer {name} estimates no maps: --map-size does not apply")
    return {}


def specs_from_args(args) -> list:
    from toolkit.run import RunSpec

    if args.name and len(args.tracker) * len(args.enhancer) > 1:
        raise ToolkitError("--name needs exactly one tracker and one enhancer")
    if args.name is not None:
        from toolkit.core.io import safe_component

        safe_component(args.name, "run")  # it becomes a folder under --results: no separator, no ..
    trackers = [tracker_spec(args, t) for t in args.tracker]
    enhancers = [enhancer_spec(args, e, explicit_map_size=len(args.enhancer) == 1) for e in args.enhancer]
    return [RunSpec(tracker=t, enhancer=e, mode=args.mode, name=args.name, roi_scale=args.roi_scale,
                    roi_feather=args.roi_feather) for t in trackers for e in enhancers]
