"""The Meshcat replay of a run: written beside the results, and rendered by a real browser."""

import os
import shutil
import subprocess

import matplotlib.image
import numpy as np
import pytest

from drake_coop.config.scenario import Scenario
from drake_coop.io.folders import write_results
from drake_coop.run import run_scenario

BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")
#: CI sets this: there the browser test must run, not be skipped.
REQUIRE_BROWSER = os.environ.get("DRAKE_COOP_REQUIRE_BROWSER") == "1"


@pytest.fixture(scope="module")
def replay_folder(tmp_path_factory):
    scenario = Scenario()
    scenario.simulation.duration = 0.6
    result = run_scenario(scenario, record=True, analyze_final_hold=False)
    assert result.status != "failed", result.error
    folder = tmp_path_factory.mktemp("run") / "out"
    write_results(result, folder)
    return folder


def test_a_recorded_run_writes_a_self_contained_replay(replay_folder):
    html = (replay_folder / "replay.html").read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500].lower()
    assert len(html) > 500_000  # the meshcat viewer and the recorded animation are inlined
    assert 'src="http' not in html  # nothing loaded from the network: it replays offline


def _screenshot(html_path, png_path, attempts: int = 2) -> str:
    """Chromium's log of taking the screenshot.

    The page gets a real-time budget (``--timeout``), not a virtual-time one: with
    ``--virtual-time-budget`` headless chromium 156 hung on this page, never taking the
    screenshot, in 2 of 6 tries on a machine with two busy cores, and twice in a row in one CI
    run. With ``--timeout`` it took it in 12 of 12 tries with four busy cores (6–9 s each), the
    scene fully drawn. A browser that still hangs is started again once, with a fresh profile:
    a hung browser says nothing about the replay, and a second hang fails the test."""
    for attempt in range(attempts):
        command = [
            BROWSER, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
            f"--user-data-dir={png_path.parent / f'profile{attempt}'}", "--window-size=1024,768",
            "--timeout=20000", "--enable-logging=stderr", "--v=0",
            f"--screenshot={png_path}", html_path.as_uri(),
        ]
        try:
            completed = subprocess.run(command, capture_output=True, text=True, timeout=120)
        except subprocess.TimeoutExpired:
            if attempt == attempts - 1:
                raise
            continue
        assert completed.returncode == 0, completed.stderr[-2000:]
        return completed.stderr
    raise AssertionError("unreachable")


def test_the_replay_renders_the_scene_in_a_headless_browser(replay_folder, tmp_path):
    if BROWSER is None:
        if REQUIRE_BROWSER:
            pytest.fail("no chromium found, and DRAKE_COOP_REQUIRE_BROWSER=1 (CI) requires it")
        pytest.skip("no chromium installed (Debian: apt-get install chromium); .ci/run installs it")
    png = tmp_path / "replay.png"
    log = _screenshot(replay_folder / "replay.html", png)
    console = [line for line in log.splitlines() if "CONSOLE" in line]
    errors = [line for line in console if "error" in line.lower() or "uncaught" in line.lower()]
    assert not errors, errors
    image = matplotlib.image.imread(png)[..., :3]  # floats in [0, 1]
    assert image.shape[:2] == (768, 1024)
    assert image.std() > 0.05  # not blank
    red, green, blue = image[..., 0], image[..., 1], image[..., 2]
    ball = (red > 0.6) & (green < 0.35) & (blue < 0.35)          # the red ball
    arms = (red > 0.6) & (green > 0.35) & (green < 0.7) & (blue < 0.35)  # the orange arms
    surface = (np.abs(red - green) < 0.1) & (green > 0.45) & (green < 0.8) & (blue < green)
    assert ball.sum() > 500, ball.sum()
    assert arms.sum() > 500, arms.sum()
    assert surface.sum() > 5000, surface.sum()
