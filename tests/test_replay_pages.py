"""The replay page beyond the distance task, in a real headless Chromium: terrain, episodes that end early, long
episodes, corrupt data, a phone's screen, and the small things (time labels, cut labels, keys, the race strip).

One browser serves the whole module (it skips or fails as tests/test_replay.py says). Long pages are built from
synthetic trajectories (no simulation), so they cost only the page's own work.
"""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest
from test_replay import CHROMIUM_FLAGS, chromium_or_skip

from fluidroll_env.control.rollout import Trajectory
from fluidroll_env.physics.params import FluidRollParams
from fluidroll_env.studies.recording import Recording, record_episode
from fluidroll_env.studies.replay import replay_html, write_replay

GROUND = (120, 110, 100)  # PALETTE["ground"], the ground line's colour (docs/see-it.md)
PIXELS_PER_METRE = 210.0  # a lane's scale at the paper's R = 0.145 m (docs/see-it.md)


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for the module."""
    chromium = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    p = sync_playwright().start()
    b = p.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_FLAGS)
    yield b
    b.close()
    p.stop()


class Page:
    """A page open in the browser, with the errors it logged."""

    def __init__(self, browser, path: str, **context):
        self.context = browser.new_context(**({"viewport": {"width": 1100, "height": 1400},
                                               "device_scale_factor": 1} | context))
        self.page = self.context.new_page()
        self.errors = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto("file://" + path)
        self.page.wait_for_selector("body[data-ready]", timeout=30_000)

    def scrub(self, frame: int) -> None:
        self.page.eval_on_selector("#scrub", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }", frame)

    def cell(self, row: int, field: str) -> str:
        return self.page.inner_text(f'#readout tr[data-controller="{row}"] td.{field}')

    def inspect(self, what: str):
        return self.page.evaluate(f"JSON.parse(JSON.stringify(window.fluidrollReplay.{what}))")

    def lanes_picture(self) -> np.ndarray:
        from PIL import Image

        return np.asarray(Image.open(io.BytesIO(self.page.locator("#lanes").screenshot())).convert("RGB"), dtype=int)

    def close(self) -> None:
        self.context.close()


def synthetic(frames: int, names=("a", "b", "c"), dt: float = 0.02) -> Recording:
    """Controllers over ``frames`` control instants with made-up smooth traces: each circulates, passing the top
    every 0.5 s, 1 s or 1.5 s."""
    t = np.arange(frames) * dt
    trajectories = []
    for k, _ in enumerate(names):
        x = 0.1 * (k + 1) * t + 0.05 * np.sin(t)
        theta = x / 0.145
        circulations = np.floor(t / (0.5 * (k + 1)))
        traces = {"time": t, "x": x, "theta": theta, "gamma": 2 * np.pi * circulations + np.sin(3 * t) - theta,
                  "motor_torque": 0.4e-3 * np.sin(0.7 * t + k), "circulations": circulations}
        trajectories.append(Trajectory(traces=traces, rewards=np.zeros(frames - 1)))
    return Recording("FluidRoll-v0", 0, list(names), trajectories, FluidRollParams(), 0.4e-3, dt)


@pytest.fixture(scope="module")
def pit():
    """FluidRollPit-v0, seed 0: pump escapes backwards over the rim at 4.12 s, pd stays in the well for 10 s."""
    recording = record_episode("FluidRollPit-v0", ["pump", "pd"], seed=0)
    assert [len(tr["x"]) for tr in recording.trajectories] == [207, 501]
    return recording


@pytest.fixture(scope="module")
def pit_page(browser, pit, tmp_path_factory):
    page = Page(browser, write_replay(pit, str(tmp_path_factory.mktemp("pit") / "pit.html")))
    yield page
    page.close()


def test_terrain_is_drawn_where_the_recorded_height_puts_it(pit, pit_page):
    """On the pit, each lane's ground line passes, column by column, where the recorded X and the terrain's ground
    under it put it relative to the carrier's centre (not a flat line)."""
    page = pit_page
    terrain, radius = pit.terrain, pit.params.body_radius
    centres = np.linspace(-4, 4, 8001)
    ground_x, ground_y = terrain.ground(centres, radius)
    for frame in (40, 150):
        page.scrub(frame)
        picture = page.lanes_picture()
        lane = page.inspect("layout")
        assert lane["scale"] == pytest.approx(PIXELS_PER_METRE) and picture.shape[1] == round(lane["width"])
        rows_seen = []
        for i, tr in enumerate(pit.trajectories):
            X = float(tr["horizontal_position"][frame])
            top = i * lane["height"]
            cx, cy = lane["width"] / 2, top + lane["groundY"] - radius * lane["scale"]
            h_now = float(terrain.height(X))
            near = np.abs(picture - np.array(GROUND)).max(axis=2) <= 12
            for u in range(20, int(lane["width"]) - 230, 23):  # left of the text block on the right
                if abs(u - cx) < radius * lane["scale"] + 6:
                    continue  # the carrier covers the ground there
                gy = np.interp(X + (u - cx) / lane["scale"], ground_x, ground_y)
                expected = cy - (gy - h_now) * lane["scale"]
                rows = np.flatnonzero(near[top + 2:top + lane["height"] - 9, u]) + top + 2
                assert rows.size and np.min(np.abs(rows - expected)) <= 2.0, (frame, i, u, expected, rows[:8])
                rows_seen.append(expected - top)
        assert max(rows_seen) - min(rows_seen) > 25  # the ground visibly rises out of the well
    lines = page.inspect("lanes[1].lines")
    X, h = float(pit.trajectories[1]["horizontal_position"][150]), float(terrain.height(
        pit.trajectories[1]["horizontal_position"][150]))
    assert f"X = {X:.3f} m, h = {h:+.3f} m" in lines
    assert any(label["text"].startswith("X ") for label in page.inspect("lanes[1].labels"))
    assert page.errors == []


def test_an_episode_that_ends_early_shows_its_end(pit, pit_page):
    """pump escapes at 4.12 s: from then on its row and lane say so, its clock and values stay as they ended,
    its lane is greyed, and its race marker sits left of x = 0 where its x puts it."""
    page = pit_page
    x_end = pit.trajectories[0]["x"][206]
    page.scrub(205)
    assert page.cell(0, "pattern") in ("swing", "circulation") and not page.inspect("lanes[0].ended")
    picture, lane = page.lanes_picture(), page.inspect("layout")
    start, end = pit.track_range()
    assert (start, end) == (-1.5, 0.5)
    marker_row = picture[lane["height"] - 8]
    columns = np.flatnonzero((marker_row == np.array([0x1F, 0x77, 0xB4])).all(axis=1))
    expected = (pit.trajectories[0]["x"][205] - start) / (end - start) * (lane["width"] - 6)
    assert columns.size and abs(columns.min() - expected) <= 2, (columns, expected)
    earth = (np.abs(picture[:lane["height"]] - np.array([225, 220, 210])).max(axis=2) <= 3).mean()
    assert earth > 0.05
    for frame in (206, 350, 500):
        page.scrub(frame)
        assert page.cell(0, "pattern") == "ended at 4.12 s: escaped the pit"
        assert "ended" in page.page.get_attribute('#readout tr[data-controller="0"]', "class")
        assert float(page.cell(0, "x")) == pytest.approx(x_end, abs=0.6e-4)
        torque = pit.trajectories[0]["motor_torque"][206] * 1e3
        assert page.cell(0, "torque") == (f"{torque:.3f}" if frame == 206 else "–")  # the motor is off after its end
        assert page.cell(1, "pattern") == "swing"
        lines = page.inspect("lanes[0].lines")
        assert "t = 4.12 s" in lines and "ended at 4.12 s: escaped the pit" in lines
        assert f"t = {frame * 0.02:.2f} s" in page.inspect("lanes[1].lines")
    picture = page.lanes_picture()
    greyed = (np.abs(picture[:lane["height"]] - np.array([225, 220, 210])).max(axis=2) <= 3).mean()
    assert greyed < 0.01  # no earth of its own colour left: the lane is veiled
    assert "-1.5 m" in page.page.inner_text("#track-caption") and "x = 0" in page.page.inner_text("#track-caption")
    assert page.errors == []


@pytest.mark.parametrize("frames", [15_000, 45_001])
def test_long_episodes_load_and_read_exactly(browser, tmp_path, frames):
    """A 15,000-frame and a 45,000-step page load without errors; the readouts at the last frame are the exact
    recorded values, and the list of passes shows the latest ones only and is not rebuilt on a step without a pass."""
    recording = synthetic(frames)
    page = Page(browser, write_replay(recording, str(tmp_path / "long.html")))
    try:
        assert page.page.get_attribute("body", "data-ready") == "true", page.page.get_attribute("body", "data-error")
        page.page.keyboard.press("End")
        assert int(page.page.get_attribute("body", "data-frame")) == frames - 1
        for i, tr in enumerate(recording.trajectories):
            assert page.cell(i, "x") == f"{tr['x'][-1]:.4f}"
            assert int(page.cell(i, "passes")) == tr["circulations"][-1]
        total = sum(int(tr["circulations"][-1]) for tr in recording.trajectories)
        assert 0 < page.page.locator("#events li").count() <= 40 < total
        assert f"{total - 40} earlier passes" in page.page.inner_text("#events-earlier")
        page.scrub(frames - 30)  # the last pass of "a" is at a multiple of 25 frames; step within a quiet stretch
        quiet = next(f for f in range(frames - 30, frames - 2) if not any(
            tr["circulations"][f + 1] != tr["circulations"][f] for tr in recording.trajectories)
            and all(tr["circulations"][f] == tr["circulations"][f - 20] for tr in recording.trajectories))
        page.scrub(quiet)
        page.page.evaluate("window.firstEvent = document.querySelector('#events li')")
        page.page.keyboard.press("ArrowRight")
        assert page.page.evaluate("window.firstEvent === document.querySelector('#events li')")
    finally:
        page.close()
    assert page.errors == []


def replay_json(text: str) -> str:
    return re.search(r'<script type="application/json" id="replay-data"[^>]*>(.*?)</script>', text, re.S).group(1)


@pytest.fixture(scope="module")
def flat():
    """FluidRoll-v0, seed 0: a circulating constant, a swinging one and the PD law."""
    return record_episode("FluidRoll-v0", ["const:0.27", "const:0.2", "pd"], seed=0)


def test_corrupt_data_shows_a_message_naming_what_is_wrong(browser, flat, tmp_path):
    """NaN, a truncated or altered embedded JSON, a null in a series: the page shows a readable message naming the
    problem (and no half-drawn player), without a console error."""
    text = replay_html(flat)
    data = replay_json(text)
    parsed = json.loads(data)
    nulled = json.loads(data)
    nulled["controllers"][2]["phi"][57] = None
    schema = json.loads(data)
    schema["schema"] = "something-else/9"
    unframed = json.loads(data)
    del unframed["frames"]
    cases = {
        "nan": (data.replace(json.dumps(parsed["controllers"][1]["x"][3]), "NaN", 1), "not valid JSON"),
        "truncated": (data[: len(data) // 2], "not valid JSON"),
        "null": (json.dumps(nulled), "controller #3 (\"pd\"): phi[57] (t = 1.14 s) is null, not a finite number"),
        "schema": (json.dumps(schema), 'schema "something-else/9"'),
        "frames": (json.dumps(unframed), "'frames' is undefined"),
    }
    for name, (bad, message) in cases.items():
        path = tmp_path / f"{name}.html"
        path.write_text(text.replace(data, bad), encoding="utf-8")
        page = Page(browser, str(path))
        try:
            assert page.page.get_attribute("body", "data-ready") == "error", name
            assert page.page.is_visible("#problem") and not page.page.is_visible("#lanes"), name
            shown = page.page.inner_text("#problem")
            assert shown.startswith("This replay cannot be shown") and message in shown, (name, shown)
        finally:
            page.close()
        assert page.errors == [], (name, page.errors)


def test_bad_values_are_refused_in_python_with_their_place():
    """From Python, a NaN in a trajectory is refused when the recording is made, naming controller, trace and
    frame; so is a missing trace."""
    recording = synthetic(50, names=("a", "b"))
    tr = recording.trajectories[1]
    tr.traces["circulations"] = tr.traces["circulations"].copy()
    tr.traces["circulations"][7] = np.nan
    with pytest.raises(ValueError, match=r"recording of 'b': circulations\[7\] \(t = 0\.14 s\) is nan, not a finite"):
        replay_html(recording)
    with pytest.raises(ValueError, match=r"recording of 'b': circulations\[7\]"):
        Recording("FluidRoll-v0", 0, ["a", "b"], recording.trajectories, FluidRollParams(), 0.4e-3, 0.02)
    del tr.traces["circulations"]
    with pytest.raises(ValueError, match=r"recording of 'b': no 'circulations' trace"):
        replay_html(recording)


def test_a_phone_sized_screen_fits_and_stays_readable(browser, flat, tmp_path):
    """At 390 × 844 CSS pixels (device pixel ratio 3): no sideways scroll, the table scrolls inside its own box,
    canvases keep their text at CSS size (backing store = CSS size × ratio) and the plots their height."""
    page = Page(browser, write_replay(flat, str(tmp_path / "phone.html")), viewport={"width": 390, "height": 844},
                device_scale_factor=3, is_mobile=True, has_touch=True)
    try:
        assert page.page.get_attribute("body", "data-ready") == "true"
        assert page.page.evaluate("document.documentElement.scrollWidth") <= 390
        for selector in ("#lanes", "#plot-x", "#plot-phi", "#plot-torque"):
            width, height, css_width, css_height = page.page.eval_on_selector(
                selector, "c => [c.width, c.height, c.clientWidth, c.clientHeight]")
            assert css_width <= 370 and width == round(css_width * 3) and height == round(css_height * 3), selector
            assert css_height >= 140, selector
        box = page.page.eval_on_selector(".table-scroll", "e => [e.getBoundingClientRect().right, e.clientWidth]")
        assert box[0] <= 390
        lines = page.inspect("lanes")
        assert all(len(lane["lines"]) >= 5 for lane in lines)
        page.page.keyboard.press("End")
        assert page.page.evaluate("document.documentElement.scrollWidth") <= 390
    finally:
        page.close()
    assert page.errors == []


def test_the_small_things(browser, flat, tmp_path):
    """A one-step episode's time labels are distinct; no time or ground label is cut at an edge; Home and End do
    not scroll the page; the race strip is labelled; x has the same decimals in the lane and the table."""
    import gymnasium as gym  # noqa: F401  (the env ids are registered by the recording's import)

    one = record_episode("FluidRoll-v0", ["const:0.27"], seed=0, env_kwargs={"max_episode_steps": 1})
    assert one.num_frames == 2
    page = Page(browser, write_replay(one, str(tmp_path / "one.html")))
    try:
        for plot in ("x", "phi", "torque"):
            labels = [label["text"] for label in page.inspect(f"plots.{plot}.labels")]
            assert len(labels) >= 2 and len(set(labels)) == len(labels), labels
            assert labels[0] == "0 s" or float(labels[0].split()[0]) == 0 and float(labels[-1].split()[0]) <= 0.02
    finally:
        page.close()

    page = Page(browser, write_replay(flat, str(tmp_path / "flat.html")), viewport={"width": 1100, "height": 700})
    try:
        for plot in ("x", "phi", "torque"):
            shown = page.inspect(f"plots.{plot}")
            assert shown["labels"][-1]["text"] == "4.0 s"
            assert all(0 <= label["left"] and label["right"] <= shown["width"] for label in shown["labels"])
        width = page.inspect("layout.width")
        for frame in range(0, 201, 20):
            page.scrub(frame)
            lanes = page.inspect("lanes")
            for i, (tr, lane) in enumerate(zip(flat.trajectories, lanes)):
                assert all(0 <= label["left"] and label["right"] <= width for label in lane["labels"])
                assert f"x = {page.cell(i, 'x')} m" in lane["lines"] and page.cell(i, "x") == f"{tr['x'][frame]:.4f}"
        page.page.evaluate("window.scrollTo(0, 400)")
        before = page.page.evaluate("window.scrollY")
        assert before > 100
        page.page.keyboard.press("End")
        assert page.page.evaluate("window.scrollY") == before
        assert int(page.page.get_attribute("body", "data-frame")) == 200
        page.page.keyboard.press("Home")
        assert page.page.evaluate("window.scrollY") == before
        assert int(page.page.get_attribute("body", "data-frame")) == 0
        caption = page.page.inner_text("#track-caption")
        start, end = flat.track_range()
        assert "race" in caption and f"{start:.1f} m" in caption and f"{end:.1f} m" in caption
    finally:
        page.close()
    assert page.errors == []
