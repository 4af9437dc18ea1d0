"""Plug-in tags (``name.tag``, issue 24 item 4) and the declarations of the built-in plug-ins (item 7).

A tag is a named set of constructor parameters declared with its plug-in (a built-in's where it declares
itself, its package's ``__init__``): ``darklighter.synthdark_s350`` loads our weights, ``nanotrack.opencv`` takes
OpenCV's preset, a bare name means the default tag. Run folders are named after the tag; ``toolkit
list`` shows the tags; an unknown tag or a tag whose file is missing is one line. The declarations
say what ``toolkit list`` shows without importing a plug-in, and are its only home.
"""

from __future__ import annotations

import inspect
import json

import pytest

from tests.conftest import REPO, shared_path
from tests.toolkit.helpers import tiny_root
from toolkit.cli import main
from toolkit.core.errors import DuplicateNameError, ToolkitError, UnknownNameError
from toolkit.core.registry import (DATASETS, ENHANCERS, TRACKERS, Registry, Tag, create_enhancer,
                                   create_tracker)

OURS = {name: REPO / "enhancers" / name / "weights" / f"{name}_synthdark_s350.pth" for name in ("darklighter", "zerodce")}
AUTHORS = {"darklighter": ("darklighter", "official_Epoch193.pth"), "zerodce": ("zerodce", "official_Epoch99.pth")}


@pytest.mark.parametrize("name", ["darklighter", "zerodce"])
def test_a_tag_stands_for_its_weights_and_a_bare_name_for_the_default_tag(name):
    assert ENHANCERS.get(name).default_tag == "authors"
    assert ENHANCERS.arguments(f"{name}.synthdark_s350") == {"weights": str(OURS[name])}
    assert ENHANCERS.arguments(name) == ENHANCERS.arguments(f"{name}.authors") == {
        "weights": str(shared_path("reference", *AUTHORS[name]))}
    # a file given beats the tag: the command line's --enhancer-weights, or the copy a Ray task received
    assert ENHANCERS.arguments(f"{name}.synthdark_s350", weights="/elsewhere.pth") == {"weights": "/elsewhere.pth"}
    assert create_enhancer(f"{name}.synthdark_s350").weights == str(OURS[name])
    assert f"{name}.synthdark_s350" in ENHANCERS and f"{name}.nope" not in ENHANCERS


def test_a_tag_sets_any_parameter_nanotrack_opencv():
    shared_path("reference", "nanotrack")
    assert TRACKERS.arguments("nanotrack.opencv") == {"preset": "opencv"}
    assert TRACKERS.arguments("nanotrack") == {"preset": "authors"}
    tracker = create_tracker("nanotrack.opencv")
    assert tracker.preset == "opencv" and tracker.config.convention == "opencv"


def test_an_unknown_tag_is_one_line_listing_the_known_tags():
    with pytest.raises(UnknownNameError) as info:
        create_enhancer("zerodce.nope")
    assert str(info.value) == ("enhancer zerodce has no tag 'nope' (its tags: zerodce.authors, "
                               "zerodce.synthdark_s350)")
    with pytest.raises(UnknownNameError, match=r"^enhancer lime has no tag 'fast': it has no tags$"):
        create_enhancer("lime.fast")
    with pytest.raises(UnknownNameError, match="unknown tracker 'csrtt.x'; did you mean 'csrt'"):
        create_tracker("csrtt.x")


def test_a_missing_tag_file_is_an_error_naming_it_never_another_tag(tmp_path, monkeypatch):
    monkeypatch.setitem(ENHANCERS.get("darklighter").tags, "authors", Tag({"weights": tmp_path / "gone.pth"}, "x"))
    for name in ("darklighter", "darklighter.authors"):
        with pytest.raises(ToolkitError) as info:
            create_enhancer(name)
        assert str(info.value) == (f"{tmp_path / 'gone.pth'}: enhancer darklighter.authors: weights file not found "
                                   "(x); pass a weights file instead; or choose another tag: darklighter.synthdark_s350")
    assert ENHANCERS.get("darklighter").availability() == (False, "no weights (darklighter.authors: its file is missing)")
    assert ENHANCERS.default_file("darklighter") is None


def test_run_folders_are_named_after_the_tags(tmp_path, capsys):
    from toolkit.run import content_digest

    root = tiny_root(tmp_path / "tiny")
    argv = ["run", "--tracker", "kcf", "--enhancer", "zerodce.synthdark_s350,zerodce", "--mode", "frame",
            "--dataset", "uavdark135", "--root", str(root), "--results", str(tmp_path), "--no-progress"]
    assert main(argv) == 0
    runs = tmp_path / "uavdark135"
    assert sorted(p.name for p in runs.iterdir()) == ["kcf_zerodce", "kcf_zerodce.synthdark_s350"]
    tagged = json.loads((runs / "kcf_zerodce.synthdark_s350" / "run.json").read_text())
    assert tagged["enhancer"] == "zerodce.synthdark_s350"
    assert tagged["config"]["enhancer_weights"] == content_digest(OURS["zerodce"])
    bare = json.loads((runs / "kcf_zerodce" / "run.json").read_text())
    assert bare["config"]["enhancer_weights"] == content_digest(shared_path("reference", *AUTHORS["zerodce"]))
    assert main(["eval", "--dataset", "uavdark135", "--root", str(root), "--results", str(runs)]) == 0
    report = json.loads((runs / "report.json").read_text())
    assert report["runs"]["kcf_zerodce.synthdark_s350"]["enhancer"] == "zerodce.synthdark_s350"
    capsys.readouterr()


def _list_lines(capsys) -> list[str]:
    assert main(["list", "enhancers"]) == 0
    return capsys.readouterr().out.splitlines()


def test_toolkit_list_shows_each_tag_whether_default_and_whether_its_file_is_here(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(ENHANCERS.get("zerodce").tags, "gone", Tag({"weights": tmp_path / "gone.pth"}, "lost"))
    assert main(["list", "enhancers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    tag_lines = {line.split()[0]: line for line in lines if line.startswith("    ")}
    assert set(tag_lines) >= {"darklighter.authors", "darklighter.synthdark_s350", "zerodce.authors",
                              "zerodce.synthdark_s350", "zerodce.gone", "enlightengan.authors"}
    assert tag_lines["darklighter.authors"].split()[1] == "default"
    ours = tag_lines["darklighter.synthdark_s350"]
    assert "default" not in ours and "darklighter_synthdark_s350.pth]" in ours and "(missing)" not in ours
    monkeypatch.chdir(tmp_path)  # a file below the current folder is shown relative to it
    shown = {line.split()[0]: line for line in _list_lines(capsys) if line.startswith("    ")}
    assert shown["zerodce.gone"].endswith("lost [weights gone.pth (missing)]")
    # each plug-in's tags follow its own line
    at = lines.index(next(line for line in lines if line.startswith("  zerodce ")))
    assert [line.split()[0] for line in lines[at + 1:at + 4]] == ["zerodce.authors", "zerodce.synthdark_s350",
                                                                  "zerodce.gone"]


def test_a_users_plugin_declares_its_tags_where_it_registers():
    registry = Registry("widget")

    @registry.register("glow", tags={"soft": {"strength": 0.2}, "hard": Tag({"strength": 0.9}, "for fog")},
                       default_tag="hard")
    class Glow:
        """Glows."""

        def __init__(self, strength: float = 0.5, weights=None):
            self.strength = strength

    assert registry.create("glow").strength == 0.9  # the default tag
    assert registry.create("glow.soft").strength == 0.2
    assert registry.create("glow.soft", strength=0.3).strength == 0.3
    assert registry.names() == ["glow"] and "glow.hard" in registry
    assert registry.tag_params("glow.soft") == {"strength": 0.2} and registry.tag_params("glow") == {}
    with pytest.raises(ToolkitError, match="default tag 'x' is not one of its tags"):
        registry.register("other", lambda: 1, tags={"a": {}}, default_tag="x")
    with pytest.raises(ToolkitError, match=r"cannot hold '\.': it separates a name from its tag"):
        registry.register("a.b", lambda: 1)
    with pytest.raises(ToolkitError, match="tag 'v.2' cannot hold"):
        registry.register("other", lambda: 1, tags={"v.2": {}})


def test_a_declared_plugin_is_imported_on_first_use_and_filled_by_its_decorator(tmp_path, monkeypatch):
    (tmp_path / "lazy_widget.py").write_text(
        "from tests.toolkit.core.test_tags import LAZY\n\n@LAZY.register('lazy')\nclass Lazy:\n    'Real.'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    LAZY.declare("lazy", "lazy_widget:Lazy", "Declared.", tags={"v1": {}})
    entry = LAZY.get("lazy")
    assert not entry.loaded and entry.description == "Declared." and entry.availability() == (True, "")
    assert type(LAZY.create("lazy.v1")).__name__ == "Lazy" and entry.loaded
    assert entry.factory.registered_name == "lazy" and entry.source == "builtin"
    LAZY.declare("taken", "lazy_widget:Lazy", "Declared.")
    with pytest.raises(DuplicateNameError, match="'taken' is registered twice: by lazy_widget.Lazy"):
        LAZY.register("taken", lambda: 1)


LAZY = Registry("widget")


@pytest.mark.parametrize("registry", [TRACKERS, ENHANCERS, DATASETS], ids=lambda r: r.kind)
def test_every_declaration_names_a_plugin_that_takes_its_tags(registry):
    """A built-in is declared once (its row: name, description, tags, extras) and needs no decorator:
    its target imports, knows its own name, takes every parameter its tags set, and its availability
    check answers. Nothing keeps a second copy equal: the row is the only home of what it says."""
    for entry in list(registry):
        if entry.source != "builtin":
            continue
        assert entry.target is not None, f"{registry.kind} {entry.name} is registered but not declared"
        factory = entry.factory
        assert registry.name_of(factory) == entry.name
        taken = inspect.signature(factory).parameters
        for tag, variant in entry.tags.items():
            assert set(variant.params) <= set(taken), f"{entry.name}.{tag}"
        for parameter in entry._defaults or {}:  # a shown default is a parameter the factory takes
            assert parameter in taken, f"{entry.name}: {parameter}"
        ok, why = entry.availability()
        assert isinstance(ok, bool) and isinstance(why, str)


def test_a_builtin_built_without_the_registry_knows_its_name():
    from enhancers.identity import Identity
    from trackers.opencv import KCFTracker

    assert Identity().name == "identity" and KCFTracker().name == "kcf"


def test_train_init_takes_a_file_or_a_tag(tmp_path):
    from pathlib import Path

    from toolkit.commands.flags import weights_file_or_tag

    assert weights_file_or_tag(Path("darklighter.synthdark_s350")) == str(OURS["darklighter"])
    assert weights_file_or_tag(tmp_path / "mine.pth") == str(tmp_path / "mine.pth")  # a file, missing or not
    assert weights_file_or_tag(Path("darklighter.pth")) == "darklighter.pth"  # no such tag: a file name
    assert weights_file_or_tag(None) is None


@pytest.mark.parametrize("package", ["trackers", "enhancers", "datasets"])
def test_every_module_that_declares_a_plugin_is_listed_where_the_registry_looks(package):
    """A built-in's module declares it, its package's ``LOCATIONS`` says where: a declaring module that
    is not listed would be silently missing from ``toolkit list`` and every lookup."""
    import importlib
    import re

    listed = set(importlib.import_module(package).LOCATIONS)
    declaring = set()
    for path in sorted((REPO / package).rglob("*.py")):
        if re.search(r"^\s*[A-Z]+\.declare(_chain)?\(", path.read_text(), re.M):
            module = path.relative_to(REPO / package).with_suffix("")
            declaring.add(str(module.parent if module.name == "__init__" else module).replace("/", "."))
    assert declaring == listed
