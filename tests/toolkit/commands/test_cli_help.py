"""Every command's ``--help`` renders (a literal ``%`` in a help string is an argparse format code), and a closed
output pipe ends a command quietly."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from toolkit.cli import build_parser, main
from tests.conftest import REPO


def _commands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(sub.choices)


@pytest.mark.parametrize("argv", [["--help"], ["-h"]] + [[c, "--help"] for c in _commands()],
                         ids=lambda argv: " ".join(argv))
def test_help_renders(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: toolkit")
    if argv[0] != "--help" and argv[0] != "-h":
        assert f"toolkit {argv[0]}" in text


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for command in _commands():
        assert command in text


def test_help_from_the_installed_entry_point():
    """The console script, as a user types it (the crash was in the top-level help)."""
    done = subprocess.run([sys.executable, "-m", "toolkit", "--help"], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-500:]
    assert "Traceback" not in done.stderr


def test_a_reader_that_goes_away_ends_the_command_quietly(monkeypatch, capsys):
    """`toolkit eval ... | head`: the closed pipe ends the command with the shell's SIGPIPE status, no
    traceback (as for any Unix filter)."""
    import toolkit.commands.list as listing

    def print_into_a_closed_pipe(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(listing, "run", print_into_a_closed_pipe)
    assert main(["list"]) == 141
    assert capsys.readouterr().err == ""
