"""Registry: registration, duplicates, did-you-mean, keyword factories, entry-point plug-ins."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from toolkit.core.errors import DuplicateNameError, ToolkitError, UnknownNameError
from toolkit.core.registry import ENHANCERS, TRACKERS, Registry, create_enhancer, create_tracker
from tests.conftest import REPO


def test_register_and_create_with_keywords():
    registry = Registry("widget")

    @registry.register("gamma")
    class Gamma:
        """A gamma widget."""

        def __init__(self, gamma: float = 0.5):
            self.gamma = gamma

    assert registry.names() == ["gamma"]
    assert registry.create("gamma", gamma=0.3).gamma == 0.3
    assert registry.get("gamma").description == "A gamma widget."
    with pytest.raises(ToolkitError, match=r"widget gamma has no parameter 'gama' \(it takes: gamma\)"):
        registry.create("gamma", gama=0.3)


def test_duplicate_name_is_an_error():
    registry = Registry("widget")
    registry.register("a", lambda: 1)
    with pytest.raises(DuplicateNameError, match=r"registered twice: by .*<lambda> \(user\) and by .*<lambda> \(user\)"):
        registry.register("a", lambda: 2)


@pytest.mark.parametrize("name", ["../../x", "a/b", "a\\b", "..", "tab\tname"])
def test_names_that_cannot_be_file_names_are_refused(name):
    with pytest.raises(ToolkitError, match="cannot be a file name"):
        Registry("widget").register(name, lambda: 1)


def test_unknown_name_suggests_closest_in_one_line():
    with pytest.raises(UnknownNameError) as info:
        create_tracker("csrtt")
    message = str(info.value)
    assert "'csrt'" in message and "did you mean" in message and "\n" not in message


def test_builtins_are_discovered_lazily():
    assert {"csrt", "kcf", "mosse", "mil"} <= set(TRACKERS.names())
    assert "identity" in ENHANCERS.names()
    assert TRACKERS.get("csrt").source == "builtin"
    assert create_enhancer("identity").learned is False


def test_entry_point_plugin_is_discovered(tmp_path):
    """A third-party package, visible only through its .dist-info, registers an enhancer and a tracker."""
    pkg = tmp_path / "night_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent('''
        import numpy as np
        from enhancers.base import Enhancer

        class Brighten(Enhancer):
            """Doubles every pixel (third-party test plug-in)."""
            def enhance(self, bgr):
                return np.clip(bgr.astype(np.int16) * 2, 0, 255).astype(np.uint8)
    '''))
    dist = tmp_path / "night_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: night-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[toolkit.enhancers]\nbrighten2x = night_plugin:Brighten\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(REPO)]))
    out = subprocess.run([sys.executable, "-m", "toolkit", "list", "enhancers"], env=env,
                         capture_output=True, text=True, check=True).stdout
    assert "brighten2x" in out and "entry point night-plugin" in out
    code = ("from toolkit.core.registry import create_enhancer; import numpy as np;"
            "print(int(create_enhancer('brighten2x')(np.full((2, 3, 3), 60, np.uint8)).max()))")
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip() == "120"


def _fake_distribution(root, name: str, module: str, source: str, entry_points: str) -> dict:
    """A third-party package visible only through its .dist-info; returns the environment that sees it."""
    (root / f"{module}.py").write_text(textwrap.dedent(source))
    dist = root / f"{name.replace('-', '_')}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(entry_points)
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(REPO)]))


def test_a_broken_plugin_is_skipped_with_one_warning(tmp_path):
    env = _fake_distribution(tmp_path, "broken-plugin", "broken_plugin", "import no_such_module_here\n",
                             "[toolkit.enhancers]\nbroken = broken_plugin:Thing\n")
    done = subprocess.run([sys.executable, "-m", "toolkit", "list", "enhancers"], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "darklighter" in done.stdout and "broken" not in done.stdout  # every other plug-in still works
    warnings = [line for line in done.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "Traceback" not in done.stderr
    assert "'broken'" in warnings[0] and "broken-plugin" in warnings[0] and "ModuleNotFoundError" in warnings[0]
    run = subprocess.run([sys.executable, "-c", "from toolkit.core.registry import create_enhancer; "
                          "print(create_enhancer('identity').name)"], env=env, capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == "identity"


def test_a_plugin_taking_a_builtin_name_is_one_line_naming_both(tmp_path):
    env = _fake_distribution(tmp_path, "clash-plugin", "clash_plugin", '''
        from enhancers.base import Enhancer
        from toolkit.core.registry import register_enhancer

        @register_enhancer("lime")
        class MyLime(Enhancer):
            """Takes a built-in name."""
    ''', "[toolkit.enhancers]\nclash = clash_plugin\n")
    done = subprocess.run([sys.executable, "-m", "toolkit", "list", "enhancers"], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert "'lime'" in line and "enhancers.lime" in line and "(builtin)" in line
    assert "clash_plugin.MyLime" in line and "entry point clash-plugin" in line


def test_looking_names_up_imports_no_torch(tmp_path):
    """``toolkit list`` and ``toolkit eval`` of run folders without run.json (whose names are split
    into tracker and enhancer by the registry, tags included) read the declarations only: neither
    imports torch (about 3 s) nor any module of an enhancer but its declaration (the packages'
    ``__init__``, the torch-free modules that declare themselves, and what they share)."""
    code = textwrap.dedent(f'''
        import sys
        from pathlib import Path

        from toolkit.cli import main

        assert main(["list"]) == 0
        root, runs = Path({str(tmp_path)!r}) / "data", Path({str(tmp_path)!r}) / "runs"
        (root / "anno").mkdir(parents=True)
        boxes = "10,10,20,20\\n11,10,20,20\\n12,11,20,20\\n"
        (root / "anno" / "s1.txt").write_text(boxes)
        for run in ("kcf_identity", "nanotrack.opencv_darklighter.synthdark_s350"):
            (runs / run).mkdir(parents=True)
            (runs / run / "s1.txt").write_text(boxes)
        assert main(["eval", "--dataset", "uavdark135", "--root", str(root), "--results", str(runs)]) == 0
        import enhancers

        declarations = {{f"enhancers.{{where}}" for where in enhancers.LOCATIONS}} | {{"enhancers.base", "enhancers.tags"}}
        heavy = [m for m in sys.modules if m.split(".")[0] == "torch"
                 or (m.startswith("enhancers.") and m not in declarations)]
        print("IMPORTED", sorted(heavy))
        assert "enhancers.darklighter" in sys.modules and "enhancers.sct" in sys.modules  # they were read
    ''')
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.splitlines()[-1] == "IMPORTED []"
    report = (tmp_path / "runs" / "report.json").read_text()
    assert '"tracker": "nanotrack.opencv"' in report and '"enhancer": "darklighter.synthdark_s350"' in report
