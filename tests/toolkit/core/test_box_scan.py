"""The one-pass box-file scanner: exactly ``float()``'s numbers, and never a file the general path refuses."""

from __future__ import annotations

import random
import struct

import numpy as np
import pytest

from toolkit.core import box_scan, io
from toolkit.core.box_scan import scan_boxes
from toolkit.core.errors import ToolkitError


def _random_token(rng: random.Random) -> str:
    kind = rng.random()
    if kind < 0.35:  # any normal double, as pysot's result writer (str()) prints it
        while True:
            x = struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0]
            if np.isfinite(x) and abs(x) >= 2.2250738585072014e-308:
                return repr(x)
    if kind < 0.6:
        return repr(rng.uniform(-2000, 2000))
    if kind < 0.85:  # hand-typed decimals: signs, leading zeros, bare points, exponents; ≤ 18 digits
        whole = "".join(rng.choice("0123456789") for _ in range(rng.randint(0, 9)))
        fraction = "".join(rng.choice("0123456789") for _ in range(rng.randint(0, 9)))
        token = rng.choice(["", "-", "+"]) + (whole or ("" if fraction else "0"))
        token += "." + fraction if fraction or rng.random() < 0.3 else ""
        if rng.random() < 0.3:
            token += rng.choice("eE") + rng.choice(["", "-", "+"]) + str(rng.randint(0, 280))
        return token
    return rng.choice(["nan", "NaN", "-nan", "+NAN", "0", "-0", "-0.0", "1e22", "9007199254740992",
                       "2.2250738585072014e-308", "1.7976931348623157e308", "0.1", "123456789012345678"])


def test_numbers_are_floats_bit_for_bit():
    rng = random.Random(0)
    tokens = [_random_token(rng) for _ in range(40_000)]
    expected = np.array([float(t) for t in tokens])
    got = scan_boxes("\n".join(",".join(tokens[i:i + 4]) for i in range(0, len(tokens), 4)).encode(), 4)
    assert got is not None  # every token above is one the scanner decides
    assert np.array_equal(got.ravel().view(np.uint64), expected.view(np.uint64))  # NaN's sign and -0.0 too


@pytest.mark.parametrize("text", ["9007199254740993,0,0,0", "1e23,0,0,0", "1.00000000000000000001,0,0,0",
                                  "1e-400,0,0,0", "4.9e-324,0,0,0"])
def test_undecided_numbers_are_left_to_the_general_path(text, tmp_path):
    """Half-way cases, more than 19 digits, subnormals: None here, and read_boxes still gives float()'s."""
    assert scan_boxes(text.encode(), 4) is None
    path = tmp_path / "boxes.txt"
    path.write_text(text)
    assert io.read_boxes(path)[0, 0] == float(text.split(",")[0])


def test_scanner_never_accepts_what_the_general_path_refuses(tmp_path, monkeypatch):
    """Random box-ish texts: where the scanner returns an array, the general path (numpy's reader and
    the line-by-line rules) returns the same bits; everything else is left to it."""
    rng = random.Random(1)
    pieces = list("0123456789.,;eE+- \t\r\nnaNi") + ["nan", "inf", "\r\n", ",,", "\ufeff", "\x00", "\x0c", "é"]
    path = tmp_path / "boxes.txt"
    texts = []
    for _ in range(1000):
        columns = rng.choice([1, 2, 4])
        if rng.random() < 0.5:
            rows = [[_random_token(rng) if rng.random() < 0.97 else rng.choice(pieces)
                     for _ in range(columns + (rng.random() < 0.05))] for _ in range(rng.randint(0, 4))]
            separator, end = rng.choice([",", " ", "\t", ";", ", "]), rng.choice(["\n", "\r\n", "\r"])
            text = end.join(separator.join(row) for row in rows) + (end if rng.random() < 0.5 else "")
        else:
            text = "".join(rng.choice(pieces) for _ in range(rng.randint(0, 24)))
        texts.append((text.encode(), columns))
    scanned = [scan_boxes(raw, columns) for raw, columns in texts]
    monkeypatch.setattr(box_scan, "scan_boxes", lambda data, columns: None)  # io reads it at each call
    accepted = 0
    for (raw, columns), fast in zip(texts, scanned):
        path.write_bytes(raw)
        try:
            general = io.read_boxes(path, columns)
        except ToolkitError:
            general = None
        if fast is not None:
            accepted += 1
            assert general is not None and general.shape == fast.shape, raw
            assert np.array_equal(general.view(np.uint64), fast.view(np.uint64)), raw
    assert accepted > 200  # the comparison covered the files the scanner decides
