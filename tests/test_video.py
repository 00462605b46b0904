"""Videos: Gymnasium's RecordVideo on both env classes, pictures drawn from recorded values, evaluate.py --video."""

from __future__ import annotations

import glob
import json
import math
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401  (registers the envs)
from fluidroll_env.control import ConstantTorque, run_episode
from fluidroll_env.envs.render import PALETTE, Lane, Renderer, RobotView
from fluidroll_env.studies.evaluation import evaluate
from fluidroll_env.studies.recording import Recording

imageio = pytest.importorskip("imageio.v3")
pytest.importorskip("imageio_ffmpeg")
pytest.importorskip("moviepy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def decoded(path: str) -> np.ndarray:
    """Every frame of a video file, decoded by ffmpeg: (frames, H, W, 3) uint8."""
    return np.stack(list(imageio.imiter(path, plugin="FFMPEG")))


def test_record_video_wrappers_write_playable_files(tmp_path):
    """Gymnasium's RecordVideo (single env) and vector RecordVideo (native vector env) write MP4s that decode to
    the frames the envs render: one per instant, the vector env's sub-envs side by side."""
    from gymnasium.wrappers import RecordVideo
    from gymnasium.wrappers.vector import RecordVideo as VectorRecordVideo

    env = gym.make("FluidRoll-v0", render_mode="rgb_array", reset_noise_scale=0.0)
    env = RecordVideo(env, str(tmp_path / "single"), episode_trigger=lambda e: e == 0, video_length=40)
    env.reset(seed=0)
    first = env.render()
    for _ in range(40):
        env.step(np.array([0.6], dtype=np.float32))
    env.close()
    (single,) = glob.glob(str(tmp_path / "single" / "*.mp4"))
    frames = decoded(single)
    assert frames.shape == (41, *first.shape)  # the reset frame and one per step
    assert np.abs(frames[0].astype(int) - first).mean() < 3.0  # lossy, but the same picture

    envs = gym.make_vec("FluidRoll-v0", num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array")
    envs = VectorRecordVideo(envs, str(tmp_path / "vector"), episode_trigger=lambda e: e == 0, video_length=20)
    envs.reset(seed=0)
    pictures = envs.render()
    assert len(pictures) == 2 and all(p.shape == first.shape and p.dtype == np.uint8 for p in pictures)
    for _ in range(20):
        envs.step(np.full((2, 1), 0.6, dtype=np.float32))
    envs.close()
    (vector,) = glob.glob(str(tmp_path / "vector" / "*.mp4"))
    frames = decoded(vector)
    height, width, _ = first.shape
    assert frames.shape == (21, height, 2 * width, 3)
    side_by_side = np.concatenate(pictures, axis=1)
    assert np.abs(frames[0].astype(int) - side_by_side).mean() < 3.0


def test_pictures_from_recorded_values_equal_the_envs_render():
    """A robot drawn from a recorded trajectory's plain values is the very picture the env rendered live."""
    env = gym.make("FluidRoll-v0", render_mode="rgb_array")
    controller = ConstantTorque(0.3)
    live = []
    env.reset(seed=3)
    controller.reset(env)
    obs, info = env.reset(seed=3)
    live.append(env.render())
    for _ in range(60):
        obs, _, _, _, info = env.step(controller.act(obs, info))
        live.append(env.render())
    trajectory = run_episode(env, controller, seed=3, max_steps=60)
    recording = Recording("FluidRoll-v0", 3, ["const:0.3"], [trajectory], env.unwrapped.params,
                          env.unwrapped.max_torque, env.unwrapped.dt)
    renderer = Renderer("rgb_array", 50)
    assert trajectory["circulations"][-1] > 0  # the picture changes pattern within these steps
    for k in (0, 17, 60):
        assert np.array_equal(renderer.draw_view(recording.view(0, k)), live[k])
    env.close()


@pytest.mark.parametrize("phi, pattern", [(0.0, "swing"), (-math.pi / 2, "swing"), (2.5, "circulation")])
def test_core_is_drawn_at_its_angle_in_its_pattern_colour(phi, pattern):
    """The core sits at r from the carrier's centre at angle φ (0 at the bottom, −π/2 ahead), blue while the core
    swings and orange once it has passed over the top."""
    renderer = Renderer("rgb_array", 50)
    view = RobotView(theta=0.3, phi=phi, motor_torque=0.0, time=0.0, x=0.0,
                     circulations=0 if pattern == "swing" else 2)
    frame = renderer.draw_view(view)
    scale = 700.0  # pixels per metre at 600 × 400 and R = 0.145 m
    cx, cy = 300, renderer.ground_y - view.body_radius * scale
    col = round(cx - view.pipe_radius * scale * math.sin(phi))
    row = round(cy + view.pipe_radius * scale * math.cos(phi))
    assert tuple(frame[row, col]) == PALETTE[pattern]
    other = "circulation" if pattern == "swing" else "swing"
    assert not np.all(frame == np.array(PALETTE[other]), axis=2).any()


def test_evaluate_writes_videos_and_the_replay_page(tmp_path):
    """evaluate.py --video --html writes an MP4 per controller, the race as MP4 and a small GIF, and replay.html,
    for the plotted episode: every lane on the same time axis."""
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "evaluate.py"), "--controllers", "const:0.27", "pd", "--episodes", "2",
         "--plot-episode", "1", "--no-progress", "--no-plots", "--video", "--html", "--out", str(out)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr
    videos = out / "videos"
    assert sorted(os.listdir(videos)) == ["const-0.27.mp4", "pd.mp4", "race.gif", "race.mp4"]
    for name in ("const-0.27.mp4", "pd.mp4"):
        assert decoded(str(videos / name)).shape == (201, 400, 600, 3)
    race = decoded(str(videos / "race.mp4"))
    assert race.shape == (201, 2 * 160, 640, 3)
    from PIL import Image

    gif = Image.open(videos / "race.gif")
    assert gif.n_frames == 101 and gif.size == (480, 2 * 120) and gif.info["duration"] == 40
    assert os.path.getsize(videos / "race.gif") < 2_000_000
    assert (out / "replay.html").stat().st_size > 0
    results = json.loads((out / "results.json").read_text())
    assert results["plot_episode"] == 1
    # The lanes show the plotted episode: const:0.27's core ends orange (it circulates), pd's blue (it swings).
    last = race[-1].astype(int)
    for lane, (colour, absent) in enumerate([("circulation", "swing"), ("swing", "circulation")]):
        picture = last[lane * 160 + 10:lane * 160 + 140, 200:440]  # around the carrier, away from text and track
        near = [(np.abs(picture - np.array(PALETTE[name])).max(axis=2) < 30).sum() for name in (colour, absent)]
        assert near[0] > 10 and near[1] == 0


def test_videos_need_an_output_folder():
    """Asking for videos or the replay page without an output folder is refused before any episode runs."""
    with pytest.raises(ValueError, match="output folder"):
        evaluate("FluidRoll-v0", ["const:0.27"], episodes=1, videos=True, out=None)
    with pytest.raises(ValueError, match="output folder"):
        evaluate("FluidRoll-v0", ["const:0.27"], episodes=1, replay=True, out=None)


def test_an_episode_that_ends_early_holds_its_last_picture():
    """Controllers whose episodes end at different steps share one time axis; the shorter one stands still."""
    from fluidroll_env.studies.video import race_frames

    env = gym.make("FluidRoll-v0")
    long = run_episode(env, ConstantTorque(0.27), seed=0, max_steps=30)
    short = run_episode(env, ConstantTorque(0.2), seed=0, max_steps=10)
    recording = Recording("FluidRoll-v0", 0, ["long", "short"], [long, short], env.unwrapped.params,
                          env.unwrapped.max_torque, env.unwrapped.dt)
    env.close()
    assert recording.num_frames == 31
    frames = list(race_frames(recording, (320, 100)))
    assert len(frames) == 31 and frames[0].shape == (200, 320, 3)
    held, last = recording.view(1, 30), recording.view(1, 10)
    assert (held.x, held.phi, held.theta) == (last.x, last.phi, last.theta)
    assert held.time == last.time == pytest.approx(0.2)  # its clock stops where its episode did
    assert last.motor_torque == pytest.approx(short["motor_torque"][10]) and held.motor_torque == 0.0
    assert recording.end(0) is None and recording.end(1) == (10, "episode ended")
    assert recording.view(1, 9).ended == "" and held.ended == last.ended == "ended at 0.20 s: episode ended"
    assert recording.lanes(30)[0].positions == (float(long["x"][30]), float(short["x"][10]))

    def earth(picture):  # the share of the lane in the ground's own colour, which the grey veil hides
        return (np.abs(picture.astype(int) - np.array(PALETTE["earth"])).max(axis=2) <= 3).mean()

    assert earth(frames[9][100:]) > 0.05 and earth(frames[30][100:]) < 0.01 and earth(frames[30][:100]) > 0.05


class _TextBoxes:
    """A pygame surface that keeps the rectangle of every picture smaller than itself blitted on it (the texts)."""

    @staticmethod
    def make(size):
        import pygame

        class Surface(pygame.Surface):
            def __init__(self, size):
                super().__init__(size)
                self.boxes = []

            def blit(self, source, dest, *args, **kwargs):
                box = super().blit(source, dest, *args, **kwargs)
                if source.get_size() != self.get_size():
                    self.boxes.append(box)
                return box

        return Surface(size)


def pit_terrain():
    env = gym.make("FluidRollPit-v0")
    env.reset(seed=0)
    terrain = env.unwrapped.core.sim.row_terrains[0]
    env.close()
    return terrain


@pytest.mark.parametrize("size, race", [((360, 240), False), ((480, 120), True), ((640, 160), True)])
def test_texts_stay_whole_and_clear_of_each_other_and_of_the_track(size, race):
    """On the pit, wherever the robot is: no text is cut at the picture's edge, none overlaps another (tick labels,
    the X/h readout), and in a race lane none reaches into the strip along the bottom."""
    terrain = pit_terrain()
    renderer = Renderer("rgb_array", 50, *size)
    width, height = size
    for X in np.linspace(-1.4, 1.4, 29):
        renderer.surface = _TextBoxes.make(size)
        view = RobotView(theta=X / 0.145, phi=0.3, motor_torque=2e-4, time=1.0, x=float(X), terrain=terrain,
                         horizontal_position=float(X), circulations=3)
        lane = Lane("pump", (31, 119, 180), (float(X), 0.2), 0, 1.5, -1.5) if race else None
        renderer.draw_view(view, lane)
        boxes = renderer.surface.boxes
        assert len(boxes) >= 5
        bottom = height - 9 if race else height
        for k, box in enumerate(boxes):
            assert box.left >= 0 and box.right <= width and box.top >= 0 and box.bottom <= bottom, (X, box)
            assert not any(box.colliderect(other) for other in boxes[k + 1:]), (X, box, boxes)


def test_the_race_strip_shows_a_robot_that_rolled_backwards():
    """A lane's marker sits where its x puts it on a track from −1.5 m to 1.5 m, left of x = 0 when x < 0."""
    renderer = Renderer("rgb_array", 50, 480, 120)
    colour = (31, 119, 180)
    for x in (-1.0, -0.25, 0.75):
        picture = renderer.draw_view(RobotView(theta=x / 0.145, phi=0.0, motor_torque=0.0, time=0.0, x=x),
                                     Lane("a", colour, (x, 0.5), 0, 1.5, -1.5))
        columns = np.flatnonzero((picture[120 - 8] == np.array(colour)).all(axis=1))
        assert columns.size and abs(columns.min() - (x + 1.5) / 3.0 * (480 - 6)) <= 1, (x, columns)
