"""Plug-ins in one file (``toolkit --plugins FILE``, ``TOOLKIT_PLUGINS``) and the README's packaged
example: the one-file code of the README's plug-in guide runs in a spawned worker as in the
process, every way of naming files loads them, a broken file is one line naming it, and the
README's ``pyproject.toml`` installs into a throwaway venv whose ``toolkit list`` shows the plug-in.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO
from tests.toolkit.helpers import plugin_files_forgotten, tiny_root
from toolkit.cli import main
from toolkit.core.io import read_boxes
from toolkit.core.registry import DATASETS, ENHANCERS, TRACKERS


def readme_guide_block(language: str) -> str:
    """The first ``language`` code block of the README's plug-in guide."""
    readme = (REPO / "README.md").read_text()
    guide = readme[readme.index("## Add your own plug-in"):]
    guide = guide[:guide.index("\n## ")]
    return re.search(rf"```{language}\n(.*?)```", guide, re.S).group(1)


@pytest.fixture(autouse=True)
def forgotten():
    with plugin_files_forgotten():
        yield


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    return tiny_root(tmp_path_factory.mktemp("tiny"))


@pytest.fixture
def gamma_file(tmp_path) -> Path:
    path = tmp_path / "gamma.py"
    path.write_text(readme_guide_block("python"))
    return path


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: ") and err.count("\n") == 1, err
    return err.strip()


def test_the_readmes_one_file_plugin_runs_in_the_workers(gamma_file, tiny, tmp_path, capsys):
    """``--workers 2`` tracks in a spawned process, which must import the file to build ``gamma``."""
    def run(workers: str) -> bytes:
        assert main(["--plugins", str(gamma_file), "run", "--tracker", "kcf", "--enhancer", "gamma", "--dataset",
                     "uavdark135", "--root", str(tiny), "--results", str(tmp_path / workers), "--workers", workers,
                     "--no-progress"]) == 0
        folder = tmp_path / workers / "uavdark135" / "kcf_gamma"
        assert (read_boxes(folder / "seq1_time.txt", columns=2)[:, 0] > 0).all()  # the enhancer ran on each frame
        return (folder / "seq1.txt").read_bytes()

    assert run("2") == run("1")
    assert ENHANCERS.get("gamma").source == f"file {gamma_file}"
    capsys.readouterr()


def test_every_way_of_naming_files_loads_each_once(tmp_path, monkeypatch, capsys):
    sources = {
        "enh_a": "from toolkit.core.registry import register_enhancer\n"
                 "@register_enhancer('enh_a')\nclass A:\n    '''Enhancer A.'''\n",
        "enh_b": "from toolkit.core.registry import register_enhancer\n"
                 "@register_enhancer('enh_b')\nclass B:\n    '''Enhancer B.'''\n",
        "trk_c": "from toolkit.core.registry import register_tracker\n"
                 "@register_tracker('trk_c')\nclass C:\n    '''Tracker C.'''\n",
        "data_d": "from toolkit.core.registry import register_dataset\n"
                  "@register_dataset('data_d')\ndef d():\n    '''Dataset D.'''\n",
    }
    paths = {}
    for name, source in sources.items():
        paths[name] = tmp_path / f"{name}.py"
        paths[name].write_text(source)
    monkeypatch.setenv("TOOLKIT_PLUGINS", os.pathsep.join([str(paths["enh_a"]), "", str(paths["enh_b"])]))
    # enh_a named again: the same file is imported once, not a clash with itself
    assert main(["--plugins", str(paths["trk_c"]), "--plugins", f"{paths['data_d']},{paths['enh_a']}", "list"]) == 0
    out = capsys.readouterr().out
    for name, registry in (("enh_a", ENHANCERS), ("enh_b", ENHANCERS), ("trk_c", TRACKERS), ("data_d", DATASETS)):
        assert registry.get(name).source == f"file {paths[name]}"
        assert re.search(rf"^  {name} .*\[file {re.escape(str(paths[name]))}\]$", out, re.M), out
    assert main(["list", "trackers"]) == 0  # loaded once per process, so a second command finds them too
    assert "trk_c" in capsys.readouterr().out


@pytest.mark.parametrize("source, expected", [
    (None, "{path}: plug-in file not found"),
    ("import numpy\nx = (\n", "{path}:2: syntax error in plug-in file: '(' was never closed"),
    ("import numpy\n\nraise RuntimeError('boom')\n", "{path}:3: importing the plug-in file raised RuntimeError: boom"),
    ("from toolkit.core.registry import register_enhancer\n@register_enhancer('lime')\nclass MyLime:\n    '''x'''\n",
     "enhancer name 'lime' is registered twice: by enhancers.lime.enhancer.LIME (builtin) and by "),
], ids=["missing", "syntax-error", "raises", "takes-a-builtin-name"])
def test_a_broken_file_is_one_line_naming_it(tmp_path, capsys, source, expected):
    path = tmp_path / "broken.py"
    if source is not None:
        path.write_text(source)
    assert main(["--plugins", str(path), "list"]) == 2
    line = one_line_error(capsys)
    assert line.startswith("toolkit: error: " + expected.format(path=path)), line
    if "registered twice" in expected:
        assert line.endswith(f"(file {path}); rename one of them")
    assert "lime" not in ENHANCERS or ENHANCERS.get("lime").source == "builtin"


def test_the_readmes_entry_point_example_installs(tmp_path):
    """The README's ``pyproject.toml`` and plug-in code, pip-installed (no deps, no build isolation)
    into a venv that sees this environment's packages: its ``toolkit list`` shows the plug-in. The
    slow part of this module (a wheel build and three interpreters, ≈ 5 s)."""
    assert "gamma" not in ENHANCERS  # the installed package is what adds it
    package = tmp_path / "my-package"
    (package / "my_package").mkdir(parents=True)
    (package / "my_package" / "__init__.py").write_text("")
    (package / "my_package" / "gamma.py").write_text(readme_guide_block("python"))
    (package / "pyproject.toml").write_text(readme_guide_block("toml"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)], check=True)
    python = venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    # the venv's "system" packages are the base interpreter's: this environment's (pip, setuptools,
    # numpy) join them by a .pth file, after the venv's own
    import site

    Path(purelib, "this_environment.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    env = dict(os.environ, PYTHONPATH=str(REPO), PIP_DISABLE_PIP_VERSION_CHECK="1")
    env.pop("TOOLKIT_PLUGINS", None)
    installed = subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                                "--no-index", str(package)], env=env, capture_output=True, text=True)
    assert installed.returncode == 0, installed.stderr[-2000:]
    listed = subprocess.run([str(python), "-m", "toolkit", "list", "enhancers"], env=env, capture_output=True,
                            text=True)
    assert listed.returncode == 0, listed.stderr[-2000:]
    assert "warning" not in listed.stderr, listed.stderr
    (line,) = [line for line in listed.stdout.splitlines() if line.startswith("  gamma ")]
    assert "Global gamma curve" in line and line.endswith("[entry point my-package]")
