"""``toolkit report``: the static results site, its content, its atomic write, and the site itself in
headless Chromium (Debian's ``chromium`` + ``chromium-driver``, driven by selenium).

The browser test is skipped only where Chromium, its driver or selenium is missing; with
``REQUIRE_BROWSER=1`` (CI) that is a failure. Its screenshots are kept in ``tests/artifacts/
report_site/`` (git-ignored) and their paths printed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import time
from html.parser import HTMLParser
from pathlib import Path

import cv2
import numpy as np
import pytest

from toolkit.cli import main
from toolkit.evaluation import per_sequence
from toolkit.evaluation.report import evaluate, save_report
from toolkit.core.registry import create_dataset
from toolkit.apps.report_site import build, frames
from toolkit.run import RunSpec, run

REPO = Path(__file__).resolve().parents[4]
COMPARE = REPO / "results" / "darklighter_acceptance" / "csrt" / "compare.json"
ARTIFACTS = REPO / "tests" / "artifacts" / "report_site"
RUNS = ("kcf_identity", "kcf_lime", "mosse_identity")


@pytest.fixture(scope="module")
def scored(tmp_path_factory):
    """Three runs (two trackers, one with LIME) on two short rendered night sequences with an
    attribute each, scored; the dataset is a copy of the render, which the site finds through its
    ``data_seq/`` + ``anno/`` layout (its name, ``rendered_night``, is not a registered one)."""
    from datasets.uavdark import load_data_seq_layout

    root = tmp_path_factory.mktemp("report_site")
    shutil.copytree(create_dataset("rendered", sequences=2, frames=40, night=True).root, root / "night")
    (root / "night" / "attributes.json").write_text(json.dumps({"render01": {"IV": True}, "render02": {"LR": True}}))
    dataset = load_data_seq_layout("rendered_night", root / "night")
    specs = [RunSpec("kcf", "identity", mode="frame"), RunSpec("kcf", "lime", mode="frame"),
             RunSpec("mosse", "identity", mode="frame")]
    run(dataset, specs, root / "runs", workers=1, progress=False)
    runs_dir = root / "runs" / dataset.name
    report = evaluate(dataset, runs_dir)
    save_report(report, runs_dir)
    return dataset, runs_dir, report


@pytest.fixture(scope="module")
def site(scored, tmp_path_factory):
    _, runs_dir, _ = scored
    out = tmp_path_factory.mktemp("site") / "site"
    assert main(["report", str(runs_dir), str(COMPARE), "--out", str(out)]) == 0
    return out


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("src", "href") and value:
                self.links.append(value)


def _links(page: Path) -> list[str]:
    parser = _Links()
    parser.feed(page.read_text())
    return parser.links


def test_site_is_self_contained_and_every_link_resolves(site):
    pages = sorted(site.rglob("*.html"))
    names = {p.relative_to(site).as_posix() for p in pages}
    assert {"index.html", "sequences.html", "seq/render01.html", "seq/render02.html"} <= names
    assert any(n.startswith("compare-") for n in names)
    for page in pages:
        for link in _links(page):
            assert not re.match(r"^[a-z]+:", link), f"{page.name} links outside the site: {link}"
            assert (page.parent / link.split("#")[0]).resolve().is_file(), f"{page}: {link} missing"
    for svg in site.rglob("*.svg"):
        text = svg.read_text()
        assert "<svg" in text and "xlink:href=\"http" not in text
    # thumbnails, never full frames, and a bounded number per sequence (night + LIME view per strip frame)
    for jpg in site.rglob("*.jpg"):
        image = cv2.imread(str(jpg))
        assert max(image.shape[:2]) <= max(frames.THUMB_SIDE, frames.SCRUB_SIDE)
    for folder in (site / "img").iterdir():
        assert len(list(folder.glob("*.jpg"))) <= build.SCRUB_FRAMES + 2 * build.STRIP_FRAMES


def test_overview_holds_the_tables_the_intervals_and_the_speed(site, scored):
    _, _, report = scored
    html = (site / "index.html").read_text()
    for table_id in ("scores", "gains", "attributes"):
        assert f'id="{table_id}"' in html
    gain = next(g for g in report["gains"] if g["subset"] == "ALL" and g["run"] == "kcf_lime")
    low, high = gain["success_gain_ci95"]
    assert f"[{low:+.3f}, {high:+.3f}]" in html
    for group in ["ALL"] + sorted(report["attribute_sequences"]):
        assert (site / "plots" / f"success_{group}.svg").is_file()
        assert f"plots/precision_{group}.svg" in html
    fps = report["runs"]["kcf_lime"]["overall"]["fps"]
    assert f">{fps:.1f}<" in html
    o = report["runs"]["kcf_lime"]["overall"]
    share = o["enhancer_ms"] / (o["enhancer_ms"] + o["tracker_ms"])
    assert f">{100 * share:.0f} %<" in html


def test_sequence_page_iou_reproduces_the_report(scored):
    """The IoU curve the sequence page draws is the one the report's success AUC came from."""
    dataset, runs_dir, report = scored
    for seq in dataset.sequences:
        for name in RUNS:
            iou = frames.frame_ious(seq.ground_truth, frames.run_boxes(runs_dir / name, seq.name, len(seq)), "pysot")
            auc = np.mean([(iou > t).mean() for t in np.arange(0, 1.05, 0.05)])
            assert auc == pytest.approx(report["runs"][name]["per_sequence"][seq.name]["success_auc"], abs=1e-12)


def test_sequence_page_shows_the_disagreement_strip_and_the_scrubber(site, scored):
    dataset, _, report = scored
    html = (site / "seq" / "render01.html").read_text()
    data = json.loads(re.search(r'<script type="application/json" id="scrub-data">(.*?)</script>', html, re.S).group(1))
    seq = dataset["render01"]
    assert data["frames"][0] == 0 and data["frames"][-1] == len(seq) - 1
    assert len(data["runs"]) == len(report["runs"]) and data["gt"][0] == [float(v) for v in seq.ground_truth[0]]
    strip = re.findall(r"<h3>frame (\d+)", html)
    assert 1 <= len(strip) <= build.STRIP_FRAMES and "0" not in strip
    assert all(f"img/render01/f{int(f):06d}_lime.jpg" in html for f in strip)  # the enhanced view of the LIME run
    night = cv2.imread(str(site / "img" / "render01" / f"f{int(strip[0]):06d}.jpg"))
    lit = cv2.imread(str(site / "img" / "render01" / f"f{int(strip[0]):06d}_lime.jpg"))
    assert night.shape == lit.shape and lit.mean() > 2 * night.mean()  # enhanced, not the night frame again
    assert (site / "plots" / "iou_render01.svg").is_file()


def test_disagreement_frames_take_the_widest_spread_spaced_apart():
    a = np.array([1.0, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9])
    b = a.copy()
    b[[0, 4, 5, 9]] = [0.0, 0.1, 0.2, 0.6]  # frame 0 (initialisation) differs most but is never shown
    assert frames.disagreement_frames([a, b], 2) == [4, 9]  # 5 is too close to 4
    assert frames.disagreement_frames([a, a], 3) == []


def test_names_from_dataset_files_become_safe_distinct_file_names():
    assert build.file_name("render01") == "render01"
    odd = [build.file_name(n) for n in ("a/b", "a_b", "a b", "../x", "Δ", "a_b-7dbde9",  # "a b" hashes to it
                                        "L" * 240, "L" * 239 + "M")]
    assert all(re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", n) and len(n) <= 87 for n in odd)
    assert len(set(odd)) == len(odd)  # a long name (an attribute of 240 characters) and a hash-like one too


def test_report_labels_never_collide(tmp_path):
    sources = [build.ReportSource(tmp_path / f"{i}" / "report.json", {"dataset": {"name": name}}, None)
               for i, name in enumerate(["rendered", "rendered-2", "rendered", "r" * 300, "a b", "a_b-7dbde9"])]
    build._label(sources, lambda s: s.report["dataset"]["name"])
    labels = [s.label for s in sources]
    assert labels[:3] == ["rendered", "rendered-2", "rendered-3"]
    assert labels[3:] == [build.file_name(n) for n in ("r" * 300, "a b", "a_b-7dbde9")]  # the one file-name rule
    assert len(set(labels)) == len(labels) and len(labels[3]) <= 87


def test_enhanced_views_are_cached(scored, site, tmp_path, monkeypatch):
    _, runs_dir, _ = scored
    first = site
    import toolkit.core.registry

    def no_enhancer(*args, **kwargs):
        raise AssertionError("the enhanced views should come from the cache")

    monkeypatch.setattr(toolkit.core.registry, "create_enhancer", no_enhancer)
    second = tmp_path / "b"
    assert main(["report", str(runs_dir), "--out", str(second)]) == 0
    enhanced = sorted(p.relative_to(first) for p in first.rglob("*_lime.jpg"))
    assert enhanced and all((first / p).read_bytes() == (second / p).read_bytes() for p in enhanced)


def test_an_interrupted_build_leaves_the_previous_site(scored, site, tmp_path, monkeypatch):
    _, runs_dir, _ = scored
    out = tmp_path / "site"
    shutil.copytree(site, out)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(build.figures, "iou_svg", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build.build_site(*build.resolve_sources([runs_dir]), out, log=lambda line: None)
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [".site.lock", "site"]  # no temporary folder left behind


def test_refuses_to_replace_a_folder_that_is_not_a_site(scored, tmp_path, capsys):
    _, runs_dir, _ = scored
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["report", str(runs_dir), "--out", str(tmp_path)]) == 2
    assert "refusing to replace it" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_report_without_its_result_files_still_gets_an_overview(scored, tmp_path, capsys):
    _, runs_dir, report = scored
    alone = tmp_path / "elsewhere" / "report.json"
    alone.parent.mkdir()
    alone.write_text(json.dumps(report))
    assert main(["report", str(alone), "--out", str(tmp_path / "site")]) == 0
    assert "no sequence pages: no result folders found" in capsys.readouterr().out
    assert not (tmp_path / "site" / "seq").exists()
    assert "No sequence pages" in (tmp_path / "site" / "sequences.html").read_text()
    assert main(["report", str(alone), "--results", str(tmp_path), "--out", str(tmp_path / "site")]) == 2


def test_no_page_for_a_sequence_whose_files_are_not_what_was_scored(scored, tmp_path, capsys):
    _, runs_dir, _ = scored
    copy = tmp_path / "runs"
    shutil.copytree(runs_dir, copy)
    result = copy / "kcf_identity" / "render02.txt"
    result.write_text(result.read_text().replace(",", ",1", 1))  # one coordinate changed after scoring
    assert main(["report", str(copy), "--out", str(tmp_path / "site")]) == 0
    assert "render02: no page" in capsys.readouterr().out
    assert (tmp_path / "site" / "seq" / "render01.html").is_file()
    assert not (tmp_path / "site" / "seq" / "render02.html").exists()


# -- in the browser ------------------------------------------------------------------------------
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1400,1000")


#: seconds the browser test waits for an install that CI runs beside the tests (.ci/run)
BROWSER_INSTALL_TIMEOUT = 900


def _wait_for_browser_install() -> None:
    """Where CI installs Chromium beside the tests, the file ``$BROWSER_INSTALL_DONE`` appears when
    the install has ended, holding ``ok`` or ``failed``."""
    done = os.environ.get("BROWSER_INSTALL_DONE")
    if not done:
        return
    deadline = time.monotonic() + BROWSER_INSTALL_TIMEOUT
    while not os.path.exists(done) and time.monotonic() < deadline:
        time.sleep(1)
    if not os.path.exists(done) or open(done).read().strip() != "ok":
        pytest.fail(f"the Chromium install beside the tests failed or did not end ({done}; its output is above)")


@pytest.fixture(scope="module")
def browser():
    _wait_for_browser_install()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        webdriver = None
    missing = [what for what, ok in (("chromium", chromium), ("chromedriver", driver_path),
                                     ("selenium", webdriver)) if not ok]
    if missing:
        message = (f"headless browser test needs {', '.join(missing)} "
                   "(apt-get install chromium chromium-driver; pip install '.[test]')")
        if os.environ.get("REQUIRE_BROWSER") == "1":
            pytest.fail(message + " (REQUIRE_BROWSER=1)")
        pytest.skip(message)
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    for flag in CHROMIUM_FLAGS + (f"--user-data-dir={profile}",):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    driver.set_page_load_timeout(30)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _check_page(driver, page: Path, shot: str, with_images: bool = True) -> None:
    """No console message of level SEVERE (script errors, failed loads), every image loaded."""
    driver.get(page.resolve().as_uri())
    driver.execute_async_script("""
        const done = arguments[arguments.length - 1];
        Promise.all(Array.from(document.images).map(i => i.decode().catch(() => null))).then(() => done());""")
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, f"{page}: {errors}"
    images = driver.execute_script(
        "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth]);")
    assert bool(images) == with_images, f"{page}: {len(images)} images"
    broken = [src for src, complete, width in images if not complete or width == 0]
    assert not broken, f"{page}: images that did not load: {broken}"
    height = driver.execute_script("return document.documentElement.scrollHeight;")
    driver.set_window_size(1400, min(max(height, 600), 6000))
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{shot}.png"
    driver.save_screenshot(str(path))
    driver.set_window_size(1400, 1000)
    print(f"screenshot: {path}")


def _column(driver, table: str, column: int) -> list[str]:
    return driver.execute_script(
        f"return Array.from(document.querySelectorAll('#{table} tbody tr')).map(r => r.cells[{column}].dataset.sort);")


def _click_header(driver, table: str, column: int) -> None:
    from selenium.webdriver.common.by import By

    driver.find_element(By.CSS_SELECTOR, f"#{table} thead th:nth-child({column + 1})").click()


def test_site_in_headless_chromium(browser, site, scored):
    from selenium.webdriver.common.by import By

    _, _, report = scored
    for page, shot in ((site / "index.html", "overview"), (site / "sequences.html", "sequences"),
                       (site / "seq" / "render01.html", "sequence_render01"),
                       (next(site.glob("compare-*/index.html")), "compare")):
        _check_page(browser, page, shot, with_images=shot != "sequences")

    # sorting: a number column high to low, then low to high; a text column A to Z; missing values last
    browser.get((site / "index.html").resolve().as_uri())
    _click_header(browser, "scores", 6)  # FPS
    fps = [float(v) for v in _column(browser, "scores", 6)]
    assert fps == sorted(fps, reverse=True)
    _click_header(browser, "scores", 6)
    assert [float(v) for v in _column(browser, "scores", 6)] == sorted(fps)
    _click_header(browser, "scores", 0)
    assert _column(browser, "scores", 0) == sorted(report["runs"])
    header = browser.find_element(By.CSS_SELECTOR, "#scores thead th:nth-child(1)")
    assert header.get_attribute("aria-sort") == "ascending"

    browser.get((site / "sequences.html").resolve().as_uri())
    _click_header(browser, "per-sequence-success_auc", 2)
    values = [float(v) for v in _column(browser, "per-sequence-success_auc", 2)]
    assert values == sorted(values, reverse=True)

    # the scrubber moves the picture and the boxes; a run's toggle hides its boxes
    browser.get((site / "seq" / "render01.html").resolve().as_uri())
    data = json.loads(browser.find_element(By.ID, "scrub-data").get_attribute("textContent"))
    last = len(data["frames"]) - 1
    browser.execute_script("const s = document.getElementById('scrub'); s.value = arguments[0];"
                           "s.dispatchEvent(new Event('input'));", last)
    image = browser.find_element(By.CSS_SELECTOR, "#scrubber img")
    assert image.get_attribute("src").endswith(data["src"][last])
    browser.execute_async_script("arguments[0].decode().then(arguments[1], arguments[1]);", image)
    assert browser.execute_script("return arguments[0].naturalWidth;", image) > 0
    rect = browser.find_element(By.CSS_SELECTOR, '#scrubber rect.run[data-run="0"]')
    assert [float(rect.get_attribute(k)) for k in ("x", "y", "width", "height")] == data["runs"][0][last]
    assert browser.find_element(By.ID, "scrub-frame").text.startswith(f"frame {data['frames'][last]}")
    browser.find_element(By.CSS_SELECTOR, 'input.run-toggle[data-run="0"]').click()
    assert rect.value_of_css_property("display") == "none"
    assert not [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]


def test_hard_sequence_filters_in_chromium_keep_what_eval_keeps(browser, site, scored):
    """The site's filter menu (JavaScript) and ``toolkit eval --hard`` (Python) keep the same sequences,
    for each of pytracking's modes, at thresholds between, below and above the sequences' statistics."""
    from selenium.webdriver.support.ui import Select
    from selenium.webdriver.common.by import By

    _, _, report = scored
    browser.get((site / "sequences.html").resolve().as_uri())
    form = browser.find_element(By.CSS_SELECTOR, "form.hard-filter")
    names = sorted(next(iter(report["runs"].values()))["per_sequence"])
    for mode, rule in per_sequence.HARD_FILTERS.items():
        values = sorted(per_sequence.statistics([r["per_sequence"][n]["success_auc"] for r in report["runs"].values()])
                        [rule.statistic] for n in names)
        for threshold in (0.0, (values[0] + values[-1]) / 2, 1.0):
            Select(form.find_element(By.NAME, "mode")).select_by_value(mode)
            browser.execute_script("const t = arguments[0].elements.threshold; t.value = arguments[1];"
                                   "t.dispatchEvent(new Event('input', {bubbles: true}));", form, f"{threshold:.6f}")
            shown = browser.execute_script("return Array.from(document.querySelectorAll("
                                           "'#per-sequence-success_auc tbody tr')).filter(r => !r.hidden)"
                                           ".map(r => r.cells[0].dataset.sort);")
            expected = per_sequence.hard_sequences(report, mode, float(f"{threshold:.6f}"))
            assert sorted(shown) == expected, (mode, threshold)
            assert form.find_element(By.NAME, "shown").text == f"{len(expected)} of {len(names)} sequences"
    assert not [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]


def test_a_report_scored_by_light_gets_the_light_panel_and_each_sequence_its_light(scored, tmp_path):
    """#33: the overview shows the gain and success by the light on the target (the figures `toolkit
    plot` draws), and each sequence page's IoU figure has the target's light along the same frames."""
    from datasets.light import dataset_levels
    from toolkit.evaluation.framewise import light_selections

    dataset, runs_dir, _ = scored
    levels = dataset_levels(dataset.sequences)
    edges = [0.0, float(np.nanmedian(np.concatenate(list(levels.values())))), 256.0]
    light = {"measure": "box", "bins": edges, "definition": "test"}
    report = evaluate(dataset, runs_dir, frame_selections=light_selections(levels, edges), light=light)
    scored_dir = tmp_path / "by_light"
    shutil.copytree(runs_dir, scored_dir)
    save_report(report, scored_dir)
    out = tmp_path / "site"
    assert main(["report", str(scored_dir), "--out", str(out)]) == 0
    overview = (out / "index.html").read_text()
    assert "By the light on the target" in overview
    for stem in ("gain_by_light", "success_by_light"):
        assert f'src="plots/{stem}.svg"' in overview and (out / "plots" / f"{stem}.svg").stat().st_size > 1000
    iou = (out / "plots" / "iou_render01.svg").read_text()
    assert iou.count('<g id="axes_') == 3  # kcf's panel, mosse's, and the light below them
    from toolkit.figures.plots import plot_report  # the same two figures for `toolkit plot`, as PNG and PDF

    written = {p.name for p in plot_report(report, tmp_path / "plots")}
    assert {"gain_by_light.png", "gain_by_light.pdf", "success_by_light.png", "success_by_light.pdf"} <= written
