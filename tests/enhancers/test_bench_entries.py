"""``toolkit bench enhancers`` is the enhancers' own bench entries: each declared with its enhancer
(its extras' ``"bench"``), living in ``enhancers/<name>/bench.py``, run in the order of ``enhancers.LOCATIONS``; the benchmark
itself names no enhancer, so a new one brings its measurements without an edit of the toolkit."""

from __future__ import annotations

import inspect
from pathlib import Path

import toolkit.core.registry as registry
from tests.conftest import shared_path
from toolkit.apps import bench
from toolkit.core.registry import ENHANCERS, Registry, resolve_target

#: the order `toolkit bench enhancers` printed them in before the entries moved to the plug-ins, with the
#: lineage added before EnlightenGAN, whose 1280×720 frame takes longest
BENCHED = ["darklighter", "zerodce", "highlightnet", "zerodce_pp", "lime", "sct", "ldenhancer", "enlightengan"]


def test_the_built_in_entries_are_declared_in_their_rows_in_the_benchmarks_order():
    benched = [entry for entry in ENHANCERS.in_declared_order() if "bench" in entry.extras]
    assert [entry.name for entry in benched] == BENCHED
    for entry in benched:
        function = resolve_target(entry.extras["bench"])
        assert function.__module__ == f"enhancers.{entry.name}.bench"  # the plug-in's own package
        assert list(inspect.signature(function).parameters) == ["threads", "repeat"]


def test_the_benchmark_names_no_enhancer():
    source = Path(bench.__file__).read_text()
    assert not [name for name in ("darklighter", "zerodce", "enlightengan") if name in source.lower()]
    assert "lime" not in inspect.getsource(bench.bench_enhancers).lower()


def test_every_declared_entry_runs_in_declared_order_even_after_one_fails(monkeypatch):
    calls = []

    def entry(name, passes):
        def print_bench(threads, repeat):
            calls.append((name, threads, repeat))
            return passes
        return print_bench

    plugins = Registry("enhancer")
    plugins.register("second", object, extras={"bench": entry("second", False)})  # registered first: runs first
    plugins.register("first", object, extras={"bench": entry("first", True)})
    plugins.register("unbenched", object)
    monkeypatch.setattr(registry, "ENHANCERS", plugins)
    assert bench.bench_enhancers(repeat=3, threads=(1,)) == 1
    assert calls == [("second", (1,), 3), ("first", (1,), 3)]


def test_zerodce_entry_prints_its_line_and_passes(capsys):
    shared_path("reference", "zerodce", "official_Epoch99.pth")
    assert resolve_target(ENHANCERS.get("zerodce").extras["bench"])(threads=(1,), repeat=1)
    line, = capsys.readouterr().out.splitlines()
    assert line.startswith("zerodce 287², ") and "max |fast − plain|" in line and "MAC per pixel" in line



def test_enhancers_restricts_the_entries_and_an_unknown_name_is_one_line(monkeypatch):
    import pytest

    from toolkit.core.errors import ToolkitError

    calls = []
    plugins = Registry("enhancer")
    for name in ("first", "second"):
        plugins.register(name, object,
                         extras={"bench": lambda threads, repeat, name=name: calls.append(name) or True})
    monkeypatch.setattr(registry, "ENHANCERS", plugins)
    assert bench.bench_enhancers(repeat=1, threads=(1,), names=["second"]) == 0
    assert calls == ["second"]
    with pytest.raises(ToolkitError, match="no bench entry for third"):
        bench.bench_enhancers(repeat=1, threads=(1,), names=["third"])
