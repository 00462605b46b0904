"""The offline replay page: one self-contained HTML file that plays a recorded episode in any browser.

The page draws every controller's robot on its own lane (as the videos do: on a terrain, over
its ground) with play/pause, a speed choice, a scrub bar and frame steps, and plots x(t), φ(t)
and T_m(t) with a cursor that follows the time; the pattern (swing until the core's first pass
over the top, circulation after it) and each pass over the top are shown as they happen, and an
episode that ended early is greyed and frozen from its end on. It loads nothing: the style, the
player (`SCRIPTS`, plain JavaScript) and the episode data (JSON, schema `SCHEMA`) are
inlined, so the file opens from disk, offline. The player checks the data before it draws and
shows a message naming what is wrong with data it cannot draw; its canvases are sized in CSS
pixels at the device pixel ratio, so the page fits a phone's screen; plots of long episodes are
drawn from each pixel column's extremes while the readouts use every value.

    python evaluate.py --controllers const:0.27 const:best pd --html --out results/   # results/replay.html

or from Python, ``write_replay(record_episode("FluidRoll-v0", ["const:0.27", "pd"]), "replay.html")``.
"""

from __future__ import annotations

import html
import json
import re
from importlib import resources

import numpy as np

from ...envs.render import PALETTE
from ...util.atomic import write_text
from ..recording import CONTROLLER_COLORS, Recording

__all__ = ["write_replay", "replay_html", "replay_data", "SCHEMA"]

SCHEMA = "fluidroll-replay/2"
DIGITS = 6
"""Decimals kept of every recorded value (m, rad, mN·m) in the page."""
SCRIPTS = ("check.js", "plots.js", "player.js")
"""The player's scripts, inlined in this order: the data's check, the plots, the player that uses both."""
TERRAIN_MARGIN = 3.0
"""How far (m) beyond the robots' farthest horizontal positions the page's terrain reaches (a lane shows ±2.3 m)."""
TERRAIN_STEP = 0.005
"""Spacing (m) of the terrain's samples in the page (coarser, up to `TERRAIN_SAMPLES` of them, on long ranges)."""
TERRAIN_SAMPLES = 20_000


def _hex(rgb) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def _rounded(values) -> list[float]:
    return [round(float(v), DIGITS) for v in np.asarray(values, dtype=float)]


def replay_data(recording: Recording) -> dict:
    """The data the page inlines (schema `SCHEMA`).

    ``{"schema", "env_id", "seed", "dt" (s), "frames", "max_torque_mNm", "track_length" (m),
    "track_start" (m), "geometry": {"body_radius", "pipe_radius", "core_diameter"} (m),
    "palette": {name: "#rrggbb"}, "terrain": null or {"X", "h", "ground_x", "ground_y"} (m: the centre path
    h(X) sampled, and the ground point under each sample), "controllers": [{"name", "color", "x" (m),
    "theta", "phi" (rad, unwrapped), "torque_mNm", "circulations", "passes": [[frame, passes so far], ...],
    "X" (m, on a terrain only), "end": null or {"frame", "reason"}}]}``; every per-frame list has one
    entry per control instant of that controller's episode, reset included.

    Raises:
        ValueError: a value that cannot be drawn (`Recording.check` names it).
    """
    recording.check()
    p = recording.params
    terrain = recording.terrain if recording.terrain is not None and not recording.terrain.is_flat else None
    controllers = []
    for i, (name, tr) in enumerate(zip(recording.names, recording.trajectories)):
        circulations = np.asarray(tr["circulations"], dtype=float).round().astype(int)
        changes = np.flatnonzero(np.diff(circulations) != 0) + 1
        end = recording.end(i)
        controllers.append({
            "name": name,
            "color": CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)],
            "x": _rounded(tr["x"]),
            "theta": _rounded(tr["theta"]),
            "phi": _rounded(tr["theta"] + tr["gamma"]),
            "torque_mNm": _rounded(np.asarray(tr["motor_torque"]) * 1e3),
            "circulations": circulations.tolist(),
            "passes": [[int(j), int(circulations[j])] for j in changes],
            **({"X": _rounded(tr["horizontal_position"])} if terrain is not None else {}),
            "end": None if end is None else {"frame": end[0], "reason": end[1]},
        })
    start, length = recording.track_range()
    return {
        "schema": SCHEMA,
        "env_id": recording.env_id,
        "seed": recording.seed,
        "dt": recording.dt,
        "frames": recording.num_frames,
        "max_torque_mNm": recording.max_torque * 1e3,
        "track_length": length,
        "track_start": start,
        "geometry": {"body_radius": p.body_radius, "pipe_radius": p.pipe_radius, "core_diameter": p.core_diameter},
        "palette": {name: _hex(rgb) for name, rgb in PALETTE.items()},
        "terrain": None if terrain is None else _terrain_samples(recording, terrain),
        "controllers": controllers,
    }


def _terrain_samples(recording: Recording, terrain) -> dict:
    """The centre path h(X) and the ground under it, sampled over the robots' range plus `TERRAIN_MARGIN`."""
    positions = np.concatenate([np.asarray(tr["horizontal_position"], dtype=float) for tr in recording.trajectories])
    lo, hi = float(positions.min()) - TERRAIN_MARGIN, float(positions.max()) + TERRAIN_MARGIN
    count = min(TERRAIN_SAMPLES, int(np.ceil((hi - lo) / TERRAIN_STEP)) + 1)
    centre = np.linspace(lo, hi, count)
    ground_x, ground_y = terrain.ground(centre, recording.params.body_radius)
    return {"X": _rounded(centre), "h": _rounded(terrain.height(centre)), "ground_x": _rounded(ground_x),
            "ground_y": _rounded(ground_y)}


def replay_html(recording: Recording, title: str | None = None) -> str:
    """The replay page of ``recording`` as one HTML document (nothing external)."""
    folder = resources.files(__package__)
    data = json.dumps(replay_data(recording), separators=(",", ":"), allow_nan=False)
    title = title or f"{recording.env_id}: {', '.join(recording.names)}"
    seed = "unseeded" if recording.seed is None else f"env.reset(seed={recording.seed})"
    parts = {
        "TITLE": html.escape(title),
        "SUBTITLE": html.escape(f"One episode ({seed}, {recording.num_frames - 1} steps of "
                                f"{recording.dt * 1e3:g} ms) of every controller, on the same time axis."),
        "FOOTER": html.escape("Written by fluidroll_env.studies.replay. Keys: space plays or pauses, the arrows "
                              "step one frame, Home and End jump to the ends; a click on a plot jumps to that time."),
        "SCHEMA": SCHEMA,
        "CSS": folder.joinpath("player.css").read_text(encoding="utf-8"),
        "SCRIPT": "\n".join(folder.joinpath(name).read_text(encoding="utf-8") for name in SCRIPTS),
        "DATA": data.replace("<", "\\u003c"),  # nothing in the data can close its <script> element
    }
    template = folder.joinpath("player.html").read_text(encoding="utf-8")
    return re.sub(r"__([A-Z]+)__", lambda m: parts[m.group(1)], template)


def write_replay(recording: Recording, path: str, title: str | None = None) -> str:
    """Write the replay page of ``recording`` to ``path`` (atomically); returns the path."""
    write_text(path, replay_html(recording, title))
    return path
