"""End to end in a real headless Chromium (Debian chromium + chromium-driver, WebDriver):
pen strokes drawn by the test arrive as the right files, with the right letter and size, and
a letters task learns from them.

Skipped when Chromium or selenium is missing, unless LFDKIT_BROWSER_TESTS=required (CI sets it).
"""

from __future__ import annotations

import json
import os
import shutil
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit_tablet.capture import parse_variable
from lfdkit_tablet.interface import TabletSource
from lfdkit_tablet.server import CaptureServer, Session

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
REQUIRED = os.environ.get("LFDKIT_BROWSER_TESTS") == "required"

try:
    import selenium  # noqa: F401
except ImportError:  # pragma: no cover
    selenium = None

if not (CHROMIUM and CHROMEDRIVER and selenium):
    if REQUIRED:
        raise RuntimeError("LFDKIT_BROWSER_TESTS=required but chromium, chromedriver or selenium is missing")
    pytest.skip("needs chromium, chromium-driver and selenium", allow_module_level=True)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--window-size=900,700"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    yield drv
    drv.quit()


def _letter_path(letter: str, size: int, rep: int) -> np.ndarray:
    """Canvas offsets (px, from the canvas centre) of a hand-drawn C or S, ``size`` x 20 px high."""
    r = 10.0 * size * (1.0 + 0.04 * rep)
    if letter == "C":
        a = np.linspace(np.deg2rad(60), np.deg2rad(300), 40)
        return np.c_[r * np.cos(a), -r * np.sin(a)]
    a1 = np.linspace(np.deg2rad(0), np.deg2rad(270), 20)  # S: upper arc then lower arc
    upper = np.c_[r / 2 * np.cos(a1), -r / 2 - r / 2 * np.sin(a1)]
    a2 = np.linspace(np.deg2rad(90), np.deg2rad(-180), 20)
    lower = np.c_[r / 2 * np.cos(a2), r / 2 - r / 2 * np.sin(a2)]
    return np.vstack([upper, lower[1:]])


def _draw(driver, canvas, points: np.ndarray) -> None:
    from selenium.webdriver.common.actions import interaction
    from selenium.webdriver.common.actions.action_builder import ActionBuilder
    from selenium.webdriver.common.actions.pointer_input import PointerInput

    pen = PointerInput(interaction.POINTER_PEN, "pen")
    actions = ActionBuilder(driver, mouse=pen, duration=15)
    x0, y0 = (int(round(v)) for v in points[0])
    actions.pointer_action.move_to(canvas, x0, y0).pointer_down(pressure=0.3, tilt_x=10, tilt_y=-5)
    for i, (x, y) in enumerate(points[1:], 1):
        actions.pointer_action.move_to(canvas, int(round(x)), int(round(y)), pressure=0.3 + 0.5 * i / len(points),
                                       tilt_x=10, tilt_y=-5)
    actions.pointer_action.pointer_up()
    actions.perform()


def _save(driver, expect: str) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    driver.find_element(By.ID, "save").click()
    WebDriverWait(driver, 10).until(lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-last-saved")
                                    == expect)


def test_handwritten_letters_arrive_and_a_letters_task_learns_them(driver, tmp_path: Path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    out = tmp_path / "letters"
    out.mkdir()
    session = Session(out=out, variables=(parse_variable("letter=C,S"), parse_variable("size=2,3")))
    server = CaptureServer(session)
    server.start()
    try:
        driver.get(server.url)
        canvas = driver.find_element(By.ID, "pad")
        expected = []
        for letter in ("C", "S"):
            for size in (2, 3):
                for rep in range(2):
                    Select(driver.find_element(By.ID, "var-letter")).select_by_value(letter)
                    Select(driver.find_element(By.ID, "var-size")).select_by_value(str(size))
                    _draw(driver, canvas, _letter_path(letter, size, rep))
                    name = f"{letter}-{size}-{rep + 1:03d}.npz"
                    _save(driver, name)
                    expected.append(name)
        console = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert console == [], console
        # a request without the token is refused, and writes nothing
        req = urllib.request.Request(server.url.split("?")[0] + "api/demonstrations", method="POST",
                                     data=b"{}", headers={"Content-Type": "application/json",
                                                          "Origin": server.url.split("/?")[0]})
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(req, timeout=10)
        assert refused.value.code == 403
    finally:
        server.stop()

    assert sorted(p.name for p in out.iterdir()) == sorted(expected)
    demos = TabletSource(folders=(str(out),)).load()
    for demo in demos:
        letter, size, _ = demo.name.split("-")
        assert demo.attrs["letter"] == letter and demo.attrs["size"] == int(size)
        assert demo.attrs["pointer_type"] == "pen"
        assert len(demo.t) >= 30 and np.all(np.diff(demo.t) > 0)
        # pen pressure arrived; the pointerup sample has pressure 0 (no button down, as the spec says)
        assert demo["pressure"][:-1].min() >= 0.29 and demo["pressure"].max() > 0.6
        assert demo["pressure"][-1] == 0.0
        assert np.allclose(demo["tilt_x"][:-1], 10)  # WebDriver's pointerUp carries no tilt
        height = np.ptp(demo["y"])  # size x 20 CSS px high, in mm
        expect = 20.0 * int(size) * 25.4 / 96
        assert 0.85 * expect < height < 1.25 * expect

    # tasks/letters.yaml's model (phase, size, letter) learns from these recordings
    task = tmp_path / "task.yaml"
    task.write_text(f"""\
name: tablet-letters
seed: 0
demonstrations: {{type: tablet, folders: [{out.name}], resample: 30}}
inputs:
  - {{name: phase, type: real}}
  - {{name: size, type: integer}}
  - {{name: letter, type: categorical, levels: [C, S]}}
outputs: [x, y]
policy:
  type: gp
  noise: 0.001
  kernel:
    type: product
    kernels:
      - {{type: matern, nu: 2.5, lengthscale: 0.1, active_dims: [phase]}}
      - {{type: integer, warp: {{type: uniform, low: 2, high: 3}}, kernel: {{type: cosine, beta: 1.0}}, active_dims: [size]}}
      - {{type: compound_symmetry, shared_variance: 0.1, category_variance: 1.0, active_dims: [letter]}}
evaluate:
  protocol: train_test
  test_fraction: 0.5
  stratify: [letter, size]
  metrics: [r2, rmse]
report: {{plots: false}}
""")
    report = lfdkit.run(task, out=tmp_path / "run")
    print("tablet letters task:", json.dumps(report["metrics"]))
    assert report["metrics"]["r2"] > 0.8, json.dumps(report["metrics"])
