"""``toolkit list``: the registered trackers, enhancers and datasets, and whether each can run here."""

from __future__ import annotations


from toolkit.commands import flags


def add_arguments(sub) -> None:
    p = sub.add_parser("list", help="list registered trackers, enhancers and datasets", formatter_class=flags.formatter)
    p.add_argument("kind", nargs="?", choices=["trackers", "enhancers", "datasets"], help="only this kind")
    p.set_defaults(func=run)


def run(args) -> int:
    from toolkit.core.registry import DATASETS, ENHANCERS, TRACKERS

    kinds = {"trackers": TRACKERS, "enhancers": ENHANCERS, "datasets": DATASETS}
    for kind, registry in kinds.items():
        if args.kind and args.kind != kind:
            continue
        print(f"{kind}:")
        for entry in registry:
            ok, why = entry.availability()
            status = "ready" if ok else f"not runnable: {why}"
            source = "" if entry.source == "builtin" else f" [{entry.source}]"
            maps = _map_size_default(entry) + _capabilities(entry) if kind == "enhancers" else ""
            print(f"  {entry.name:<16} {status:<10} {entry.description}{source}{maps}")
    return 0


def _map_size_default(entry) -> str:
    """Which map size each command uses for a learned enhancer (``--map-size``), as ``toolkit list`` shows it."""
    import inspect

    try:
        parameter = inspect.signature(entry.factory).parameters.get("map_size")
    except (TypeError, ValueError):
        return ""
    if parameter is None or parameter.default is inspect.Parameter.empty:
        return ""
    tracking = f"{parameter.default} px" if parameter.default else "full resolution"
    return f" [maps: run/track {tracking}, enhance full resolution; --map-size N]"


def _capabilities(entry) -> str:
    """What else a command can do with an enhancer: train it (a training recipe), export it (a network)."""
    marks = [mark for mark, has in (("trainable", getattr(entry.factory, "training_recipe", None)),
                                    ("export", getattr(entry.factory, "learned", False))) if has]
    return f" [{', '.join(marks)}]" if marks else ""
