"""The ``toolkit`` command line: the parser assembled from :mod:`toolkit.commands`, and the one place
that turns a user error into one line, ``toolkit: error: <file>:<line>: <what>``, with exit code 2
(``TOOLKIT_DEBUG=1`` shows the traceback instead), and a stop by a signal into one line with exit
code 128 + the signal's number (130 for Ctrl-C, 143 for SIGTERM)."""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from typing import Optional

from toolkit.commands import COMMANDS, flags
from toolkit.core import plugin_files
from toolkit.core.errors import ToolkitError
from toolkit.core.signals import Interrupted


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="toolkit",
        formatter_class=flags.formatter,
        description="Benchmark visual object trackers in the dark, with and without low-light enhancers.",
        epilog="examples:\n"
               "  toolkit list\n"
               "  toolkit run --tracker csrt,kcf --enhancer identity\n"
               "  toolkit run --tracker csrt --enhancer identity --dataset uavdark135 --root ~/data/UAVDark135\n"
               "  toolkit --plugins my_enhancer.py run --tracker csrt --enhancer my_enhancer\n"
               "  toolkit demo",
    )
    parser.add_argument("--plugins", type=flags.csv_list, action="append", default=[], metavar="FILE[,FILE...]",
                        help="import plug-ins from these Python files first (repeatable; their @register_* "
                             "decorators add them; also $TOOLKIT_PLUGINS, a list of files separated by "
                             f"{os.pathsep!r})")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    for name in COMMANDS:
        importlib.import_module(f"toolkit.commands.{name}").add_arguments(sub)
    return parser


def main(argv: Optional[list[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        plugin_files.load([*plugin_files.from_environment(), *(path for group in args.plugins for path in group)])
        return args.func(args) or 0
    except ToolkitError as exc:
        if os.environ.get("TOOLKIT_DEBUG"):
            raise
        print(f"toolkit: error: {exc}", file=sys.stderr)
        return 2
    except Interrupted as stop:  # a command that stops on signals says what it kept
        print(f"toolkit: stopped by {stop.signame}" + (f" ({stop.note})" if stop.note else ""), file=sys.stderr)
        return stop.exit_code
    except KeyboardInterrupt:
        print("toolkit: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `toolkit eval ... | head`: the reader is gone, as for any Unix filter
        _silence_stdout()
        return 128 + signal.SIGPIPE


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit does not raise the broken pipe again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # a stdout without a descriptor (io.UnsupportedOperation is both)
        pass


if __name__ == "__main__":
    sys.exit(main())
