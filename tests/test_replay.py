"""The offline replay page: self-contained and small, and it works in a real headless Chromium.

The browser test drives the system's Chromium (Debian: ``apt-get install chromium``) with
Playwright (``pip install playwright``; it downloads no browser here). Without them it skips,
saying how to install them, unless ``FLUIDROLL_REQUIRE_BROWSER=1`` (set by CI), which makes it
fail instead. ``FLUIDROLL_CHROMIUM`` names another Chromium binary. The stored screenshot is
``tests/data/replay-lanes-frame100.png``; ``FLUIDROLL_UPDATE_SCREENSHOTS=1`` rewrites it.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import shutil
import tempfile
import time

import numpy as np
import pytest

from fluidroll_env.studies.recording import record_episode
from fluidroll_env.studies.replay import SCHEMA, replay_html, write_replay

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
SCREENSHOT = os.path.join(DATA, "replay-lanes-frame100.png")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"]


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def page_data(text: str) -> dict:
    match = re.search(r'<script type="application/json" id="replay-data"[^>]*>(.*?)</script>', text, re.S)
    return json.loads(match.group(1))


@pytest.fixture(scope="module")
def recording():
    """One episode (seed 0) of a circulating, a swinging and a feedback controller on FluidRoll-v0."""
    return record_episode("FluidRoll-v0", ["const:0.27", "const:0.2", "pd"], seed=0)


def test_page_is_self_contained_and_small():
    """Eight controllers over one 4 s episode make a page under 2 MB that names nothing outside itself and
    carries every controller's recorded values and passes over the top."""
    specs = ["zero", "const:0.2", "const:0.24", "const:0.27", "const:0.4", "paper-exp", "pd", "const:best"]
    recording = record_episode("FluidRoll-v0", specs, seed=0)
    text = replay_html(recording)
    assert len(text.encode("utf-8")) < 2_000_000
    assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I)  # no address anywhere
    assert not re.search(r"<(link|img|iframe)\b|\bsrc=|@import|fetch\(|XMLHttpRequest", text)
    data = page_data(text)
    assert data["schema"] == SCHEMA and data["frames"] == 201 and len(data["controllers"]) == 8
    for entry, name, tr in zip(data["controllers"], recording.names, recording.trajectories):
        assert entry["name"] == name
        assert np.allclose(entry["x"], tr["x"], atol=1e-6) and np.allclose(entry["phi"], tr.phi, atol=2e-6)
        # one entry per pass over the top, at the instant the count moved
        assert len(entry["passes"]) == len(set(tr["circulations"])) - 1
        for frame, count in entry["passes"]:
            assert tr["circulations"][frame] == count > tr["circulations"][frame - 1]
    assert any(c["passes"] for c in data["controllers"]) and not data["controllers"][0]["passes"]


def test_names_cannot_break_out_of_the_page(recording):
    """A controller name with markup stays text: the inlined data cannot close its script element."""
    recording.names[0] = "</script><script>alert(1)</script>"
    try:
        text = replay_html(recording, title="<b>t</b>")
    finally:
        recording.names[0] = "const:0.27"
    assert text.count("</script>") == 2 and "<b>t</b>" not in text
    assert page_data(text)["controllers"][0]["name"] == "</script><script>alert(1)</script>"


def chromium_or_skip() -> str:
    """The Chromium binary to test with; skips (or, with FLUIDROLL_REQUIRE_BROWSER=1, fails) without one."""
    path = os.environ.get("FLUIDROLL_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    problem = None
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        problem = "Playwright is not installed (pip install playwright; it uses the system's Chromium)"
    if problem is None and not (path and os.access(path, os.X_OK)):
        problem = "no Chromium found (Debian/Ubuntu: apt-get install chromium; or set FLUIDROLL_CHROMIUM)"
    if problem:
        if os.environ.get("FLUIDROLL_REQUIRE_BROWSER") == "1":
            pytest.fail(f"the browser test is required here, but {problem}")
        pytest.skip(problem)
    return path


def differences(png_a: bytes, png_b: bytes) -> tuple[float, float]:
    """Mean absolute pixel difference (0–255) and the fraction of pixels off by more than 40 in a channel."""
    from PIL import Image

    a, b = (np.asarray(Image.open(io.BytesIO(p)).convert("RGB"), dtype=int) for p in (png_a, png_b))
    assert a.shape == b.shape, (a.shape, b.shape)
    diff = np.abs(a - b)
    return float(diff.mean()), float((diff.max(axis=2) > 40).mean())


def test_replay_page_in_headless_chromium(recording, tmp_path):
    """In Chromium, from a file and offline: no console errors, it plays (at the speed chosen), scrubbing shows
    the recorded x and φ of that frame, frame steps move one frame, and the lanes at a fixed frame look as stored."""
    chromium = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    page_path = write_replay(recording, str(tmp_path / "replay.html"))
    errors, requests = [], []
    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        context = p.chromium.launch_persistent_context(
            profile, executable_path=chromium, headless=True, args=CHROMIUM_FLAGS,
            viewport={"width": 1100, "height": 1400}, device_scale_factor=1,
        )
        try:
            page = context.new_page()
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto("file://" + page_path)
            page.wait_for_selector("body[data-ready=true]", timeout=10_000)

            def frame() -> int:
                return int(page.get_attribute("body", "data-frame"))

            def readout(row: int, field: str) -> float:
                return float(page.inner_text(f'#readout tr[data-controller="{row}"] td.{field}'))

            # It plays, and at speed 0.1 no faster than a tenth of real time.
            page.select_option("#speed", "1")
            page.click("#play")
            page.wait_for_function("Number(document.body.dataset.frame) >= 60", timeout=15_000)
            page.click("#play")
            assert page.get_attribute("body", "data-playing") == "false" and readout(0, "x") > 0.1
            page.select_option("#speed", "0.1")
            start = frame()
            t0 = time.monotonic()
            page.click("#play")
            time.sleep(0.5)
            page.click("#play")
            elapsed = time.monotonic() - t0
            assert frame() - start <= 0.1 * elapsed / recording.dt + 1

            # Scrubbing shows the recorded values of that frame.
            def scrub(to: int) -> None:
                page.eval_on_selector("#scrub", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }", to)

            for target in (137, 23):
                scrub(target)
                assert frame() == target and page.inner_text("#clock") == f"t = {target * recording.dt:.2f} s"
                for i, tr in enumerate(recording.trajectories):
                    assert abs(readout(i, "x") - tr["x"][target]) <= 0.51e-4
                    assert abs(readout(i, "phi") - wrap(tr.phi[target])) <= 0.51e-3
                    assert int(readout(i, "passes")) == tr["circulations"][target]
            page.click("#step-forward")
            assert frame() == 24 and abs(readout(2, "x") - recording.trajectories[2]["x"][24]) <= 0.51e-4
            page.click("#step-back")
            page.click("#step-back")
            assert frame() == 22
            passes = recording.trajectories[0]["circulations"]
            scrub(int(np.argmax(passes > 0)))  # const:0.27's first pass over the top is listed as it happens
            assert page.locator("#events li").count() >= 1 and "const:0.27, pass 1" in page.inner_text("#events")
            assert page.inner_text('#readout tr[data-controller="0"] td.pattern') == "circulation"
            assert page.inner_text('#readout tr[data-controller="1"] td.pattern') == "swing"

            # The lanes at frame 100 look as stored; the next frame does not (the comparison tells frames apart).
            scrub(100)
            shot = page.locator("#lanes").screenshot()
            if os.environ.get("FLUIDROLL_UPDATE_SCREENSHOTS") == "1":
                os.makedirs(DATA, exist_ok=True)
                with open(SCREENSHOT, "wb") as f:
                    f.write(shot)
            with open(SCREENSHOT, "rb") as f:
                stored = f.read()
            mean, fraction = differences(shot, stored)
            assert mean < 0.5 and fraction < 0.002, (mean, fraction)
            scrub(101)
            mean, fraction = differences(page.locator("#lanes").screenshot(), stored)
            assert mean > 0.5 or fraction > 0.002, (mean, fraction)
        finally:
            context.close()
    assert errors == []
    assert all(url.startswith("file://") for url in requests), requests
