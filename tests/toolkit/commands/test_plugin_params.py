"""--tracker-param / --enhancer-param: any constructor parameter of a plug-in from the command line."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.conftest import shared_path
from toolkit.cli import build_parser, main
from toolkit.commands.flags import specs_from_args


def specs(*argv: str) -> list:
    return specs_from_args(build_parser().parse_args(["run", *argv]))


def test_values_are_read_as_json_else_as_strings():
    (spec,) = specs("--tracker", "nanotrack", "--tracker-param", "preset=opencv", "--tracker-param", "threads=2",
                    "--enhancer", "lime", "--enhancer-param", "alpha=0.3", "--enhancer-param", "denoise=true")
    assert spec.tracker.params == {"preset": "opencv", "threads": 2}
    assert spec.enhancer.params == {"alpha": 0.3, "denoise": True}


@pytest.mark.parametrize("argv, message", [
    (["--tracker", "kcf", "--tracker-param", "foo=1"], "tracker kcf has no parameter 'foo' (it takes: none)"),
    (["--tracker", "kcf", "--enhancer", "lime", "--enhancer-param", "gama=0.5"], "enhancer lime has no parameter 'gama'"),
    (["--tracker", "nanotrack", "--tracker-param", "weights=x", "--tracker-weights", "."], "given twice"),
])
def test_bad_parameters_are_one_line_errors(argv, message, capsys):
    assert main(["run", *argv, "--dataset", "rendered", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_not_key_value_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--tracker", "kcf", "--tracker-param", "preset"])
    assert "expected KEY=VALUE" in capsys.readouterr().err


def test_the_parameter_reaches_the_plug_in_and_run_json(tmp_path):
    image = cv2.imread(str(shared_path("data", "lime_lowlight", "1.png")))[:48, :64]
    cv2.imwrite(str(tmp_path / "a.png"), image)
    outputs = {}
    for alpha in ("0.05", "0.6"):
        assert main(["enhance", "--enhancer", "lime", "--enhancer-param", f"alpha={alpha}", "--out",
                     str(tmp_path / alpha), str(tmp_path / "a.png")]) == 0
        outputs[alpha] = cv2.imread(str(tmp_path / alpha / "a.png"))
    assert not np.array_equal(outputs["0.05"], outputs["0.6"])  # the smoothness weight really changed
    assert main(["run", "--tracker", "nanotrack", "--tracker-param", "preset=opencv", "--dataset", "rendered",
                 "--results", str(tmp_path / "runs"), "--sequences", "render01", "--no-progress"]) == 0
    record = json.loads((tmp_path / "runs" / "rendered" / "nanotrack_identity" / "run.json").read_text())
    assert "opencv" in json.dumps(record)
