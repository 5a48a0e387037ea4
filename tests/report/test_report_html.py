"""report.html: self-contained (data URIs), animations from image sequences, and it loads in a
real headless Chromium with no console errors and every image decoded."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from lfdkit.report.html import image_sequences, render


def _png(path: Path, value: int) -> None:
    from PIL import Image

    Image.fromarray(np.full((20, 30, 3), value, dtype=np.uint8)).save(path)


def _run_folder(tmp_path: Path) -> dict:
    for i in range(3):
        _png(tmp_path / f"tiago_door_r0.55_{i}.png", 60 * i)
    _png(tmp_path / "policy.png", 200)
    return {"task": "demo <b>", "seed": 0, "lfdkit_version": "0.1.0", "n_demonstrations": 3, "n_holdout": 0,
            "outputs": ["x"], "metrics": {"rmse": 0.5, "rmse_per_fold": [0.4, 0.6]},
            "details": {"metric_units": {"rmse": "m"}}, "timings_s": {"learn": 1.0},
            "artifacts": ["policy.png", "report.json", "tiago_door_r0.55_0.png", "tiago_door_r0.55_1.png",
                          "tiago_door_r0.55_2.png"]}


def test_sequences_and_singles():
    seqs, singles = image_sequences(["a_0.png", "a_1.png", "b_0.png", "c.png", "x.json", "a_10.png"])
    assert seqs == {"a": ["a_0.png", "a_1.png", "a_10.png"]}
    assert singles == ["b_0.png", "c.png"]


def test_page_is_self_contained_and_escaped(tmp_path):
    page = render(_run_folder(tmp_path), tmp_path, "name: demo\n")
    assert "demo &lt;b&gt;" in page and "<b>" not in page.split("<body>")[1].split("<h2>")[0]
    srcs = [s.split('"')[0] for s in page.split('src="')[1:]]
    assert len(srcs) == 2 and srcs[0].startswith("data:image/gif;base64,") and srcs[1].startswith("data:image/png")
    assert "http://" not in page and "https://" not in page


def test_a_run_writes_report_html_and_lists_it(task_file, tmp_path):
    import json

    import lfdkit

    text = task_file.read_text().replace("report:\n  plots: false\n", "report:\n  plots: true\n")
    task_file.write_text(text)
    report = lfdkit.run(task_file, out=tmp_path / "run")
    page = (tmp_path / "run" / "report.html").read_text(encoding="utf-8")
    assert "report.html" in report["artifacts"]
    assert "report.html" in json.loads((tmp_path / "run" / "report.json").read_text())["artifacts"]
    assert "rmse" in page and page.count("data:image/png;base64,") >= 1
    task_file.write_text(text.replace("plots: true", "plots: true\n  html: false"))
    report = lfdkit.run(task_file, out=tmp_path / "run2")
    assert not (tmp_path / "run2" / "report.html").exists() and "report.html" not in report["artifacts"]


CHROMIUM = shutil.which("chromium")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.mark.slow
@pytest.mark.skipif(not (CHROMIUM and CHROMEDRIVER) and os.environ.get("LFDKIT_BROWSER_TESTS") != "required",
                    reason="needs chromium and chromium-driver (CI sets LFDKIT_BROWSER_TESTS=required)")
def test_page_loads_in_headless_chromium(tmp_path):
    pytest.importorskip("selenium") if os.environ.get("LFDKIT_BROWSER_TESTS") != "required" else None
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    page = tmp_path / "report.html"
    page.write_text(render(_run_folder(tmp_path), tmp_path, "name: demo\n"), encoding="utf-8")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    try:
        driver.get(page.as_uri())
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.alt]);")
        assert len(images) == 2 and all(ok and width > 0 for ok, width, _ in images), images
        errors = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == [], errors
    finally:
        driver.quit()
