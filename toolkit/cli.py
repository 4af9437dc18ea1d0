"""The ``toolkit`` command line: the parser assembled from :mod:`toolkit.commands`, and the one place
that turns a user error into one line, ``toolkit: error: <file>:<line>: <what>``, with exit code 2
(``TOOLKIT_DEBUG=1`` shows the traceback instead)."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Optional

from toolkit.commands import COMMANDS, flags
from toolkit.core.errors import ToolkitError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="toolkit",
        formatter_class=flags.formatter,
        description="Benchmark visual object trackers in the dark, with and without low-light enhancers.",
        epilog="examples:\n"
               "  toolkit list\n"
               "  toolkit run --tracker csrt,kcf --enhancer identity\n"
               "  toolkit run --tracker csrt --enhancer identity --dataset uavdark135 --root ~/data/UAVDark135\n"
               "  toolkit demo",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    for name in COMMANDS:
        importlib.import_module(f"toolkit.commands.{name}").add_arguments(sub)
    return parser


def main(argv: Optional[list[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args) or 0
    except ToolkitError as exc:
        if os.environ.get("TOOLKIT_DEBUG"):
            raise
        print(f"toolkit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("toolkit: interrupted (finished sequences are kept; run again to resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
