"""Videos of a recorded episode: one MP4 per controller, and the race of all of them as MP4 and GIF.

The race stacks one lane per controller (its robot, drawn by the envs' `Renderer` from the
recorded trajectory, with its name, distance, pattern and torque) on the same time axis;
a strip along the bottom of every lane shows all robots' distances on one scale. Frames
are encoded by imageio's writers (ffmpeg's H.264 for MP4, Pillow for the GIF); every file
is written atomically.

    python evaluate.py --controllers const:0.27 const:best pd --video --out results/

writes ``results/videos/<controller>.mp4``, ``race.mp4`` and ``race.gif``; from Python,
``write_videos(record_episode("FluidRoll-v0", ["const:0.27", "pd"]), "videos/")``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np

from ..envs.render import HEIGHT, WIDTH, Lane, Renderer
from ..util.atomic import atomic_save
from ..util.progress import progress_bar
from .recording import Recording, controller_color, file_stem

__all__ = ["write_videos", "check_video_support", "race_frames", "controller_frames", "write_mp4", "write_gif",
           "LANE_SIZE"]

LANE_SIZE = (640, 160)
"""Width and height (pixels) of one controller's lane in the race."""
SEPARATOR = (120, 120, 120)
"""Colour of the line between two lanes."""


def check_video_support() -> None:
    """Raise ``ValueError`` naming what to install unless pygame, imageio and its ffmpeg are importable."""
    import importlib.util

    missing = [name for name in ("pygame", "imageio", "imageio_ffmpeg", "PIL") if not importlib.util.find_spec(name)]
    if missing:
        raise ValueError(f"videos need {', '.join(missing)}: pip install \"fluidroll_env[video]\"")


def controller_frames(recording: Recording, i: int, size: tuple[int, int] = (WIDTH, HEIGHT)) -> Iterator[np.ndarray]:
    """Controller ``i``'s robot, one (H, W, 3) uint8 frame per control instant."""
    renderer = Renderer("rgb_array", 1.0 / recording.dt, *size)
    try:
        lane = Lane(recording.names[i], controller_color(i))
        for frame in range(recording.num_frames):
            yield renderer.draw_view(recording.view(i, frame), lane)
    finally:
        renderer.close()


def race_frames(recording: Recording, lane_size: tuple[int, int] = LANE_SIZE, every: int = 1) -> Iterator[np.ndarray]:
    """The race: every controller's lane stacked top to bottom, one frame per ``every`` control instants."""
    renderer = Renderer("rgb_array", 1.0 / recording.dt, *lane_size)
    try:
        for frame in range(0, recording.num_frames, every):
            lanes = recording.lanes(frame)
            pictures = [renderer.draw_view(recording.view(i, frame), lanes[i]) for i in range(len(lanes))]
            for picture in pictures[1:]:
                picture[:2] = SEPARATOR
            yield np.concatenate(pictures, axis=0)
    finally:
        renderer.close()


def write_mp4(path: str, frames, fps: float, *, total: int | None = None, progress: bool = False) -> str:
    """Encode ``frames`` ((H, W, 3) uint8) as H.264 MP4 at ``fps`` into ``path``, atomically; returns the path."""
    import imageio.v2 as imageio

    def save(tmp: str) -> None:
        writer = imageio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", quality=7,
                                    pixelformat="yuv420p", macro_block_size=8, ffmpeg_log_level="error")
        try:
            for frame in _progress(frames, total, os.path.basename(path), progress):
                writer.append_data(frame)
        finally:
            writer.close()

    atomic_save(save, path, suffix=".mp4")
    return path


def write_gif(path: str, frames, fps: float, *, total: int | None = None, progress: bool = False,
              colors: int = 64) -> str:
    """Write ``frames`` as a looping GIF at ``fps`` into ``path``, atomically (``colors`` per frame); returns it."""
    from PIL import Image

    images = [Image.fromarray(frame).quantize(colors, method=Image.Quantize.MEDIANCUT)
              for frame in _progress(frames, total, os.path.basename(path), progress)]
    atomic_save(lambda tmp: images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], loop=0,
                                           duration=round(1000.0 / fps), optimize=True), path, suffix=".gif")
    return path


def _progress(frames, total: int | None, desc: str, enabled: bool) -> Iterator[np.ndarray]:
    """``frames``, counted on a progress bar."""
    bar = progress_bar(total or 0, desc, enabled and total is not None, unit="frame", leave=False)
    try:
        for frame in frames:
            yield frame
            bar.update(1)
    finally:
        bar.close()


def write_videos(recording: Recording, folder: str, *, fps: float | None = None, gif_fps: float = 25.0,
                 lane_size: tuple[int, int] = LANE_SIZE, gif_lane_size: tuple[int, int] = (480, 120),
                 progress: bool = False) -> dict[str, str]:
    """Write ``<controller>.mp4`` for every controller, ``race.mp4`` and ``race.gif`` into ``folder``.

    Args:
        recording: the episode to show.
        folder: where the files go (created if needed).
        fps: frames per second of the MP4 files (default: one frame per control step, real time).
        gif_fps: frames per second of the GIF (it shows every k-th control instant, in real time).
        lane_size: one lane's width and height in pixels in the race MP4.
        gif_lane_size: the same in the GIF.
        progress: show a progress bar per file.

    Returns:
        The paths written, keyed by controller name, ``"race.mp4"`` and ``"race.gif"``.
    """
    rate = 1.0 / recording.dt
    fps = rate if fps is None else float(fps)
    every = max(1, round(rate / gif_fps))
    os.makedirs(folder, exist_ok=True)
    n = recording.num_frames
    paths: dict[str, str] = {}
    stems: set[str] = set()
    for i, name in enumerate(recording.names):
        stem = file_stem(name)
        while stem in stems:
            stem += "-"
        stems.add(stem)
        paths[name] = write_mp4(os.path.join(folder, f"{stem}.mp4"), controller_frames(recording, i), fps,
                                total=n, progress=progress)
    paths["race.mp4"] = write_mp4(os.path.join(folder, "race.mp4"), race_frames(recording, lane_size), fps,
                                  total=n, progress=progress)
    paths["race.gif"] = write_gif(os.path.join(folder, "race.gif"), race_frames(recording, gif_lane_size, every),
                                  rate / every, total=len(range(0, n, every)), progress=progress)
    return paths
