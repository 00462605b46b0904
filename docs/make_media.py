"""Draw the documentation's pictures: the robot, every env id's GIF, and the race of the README.

    python docs/make_media.py                 # all of them
    python docs/make_media.py race            # only the race (after shipping a new agent)
    python docs/make_media.py picture envs    # the others
    python docs/make_media.py replay          # the replay page's screenshots (needs Chromium and Playwright)

* ``picture``: ``docs/figures/fluidroll.png``, FluidRoll-v0 at 0.24 mN·m from rest, at the frame
  where the core is farthest forward;
* ``envs``: ``docs/figures/envs/<id>.gif`` for every id of the registry, the task's showcase controller
  (``pd`` runs on its estimate for an id that observes its sensors) on ``env.reset(seed=0)``, 360 × 240
  pixels at 12.5 frames per second (real time), and the episode's last frame;
* ``race``: ``docs/figures/race.gif``, the ``videos/race.gif`` that
  ``python evaluate.py --controllers const:0.27 const:best pd agents/pretrained/ppo-FluidRoll-v0.zip
  --video`` writes (20 episodes, seeds 0–19; the race is episode 0), run into a temporary folder;
* ``replay``: ``docs/figures/replay/*.png``, screenshots of replay pages in headless Chromium (driven by
  Playwright; ``FLUIDROLL_CHROMIUM`` names the binary): ``pit.png`` (``pump`` and ``pd`` on
  FluidRollPit-v0, seed 0, at 6 s: pump escaped at 4.12 s), ``hill.png`` (the same on FluidRollHill-v0, at
  3 s), ``phone.png`` (FluidRoll-v0's ``const:0.27``, ``const:best`` and ``pd`` at 390 × 844 CSS pixels,
  device pixel ratio 2, at 2 s) and ``long.png`` (``const:0.27``, ``pd`` and ``zero`` over 45,000 steps,
  15 minutes, at its last frame).

``--out FOLDER`` writes into another folder than ``docs/figures``. Every file is written atomically.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import fluidroll_env  # noqa: E402,F401  (registers the envs)
from fluidroll_env.envs.registry import ENV_IDS, TASKS  # noqa: E402
from fluidroll_env.util.atomic import atomic_save  # noqa: E402

FIGURES = os.path.join(ROOT, "docs", "figures")
JOBS = ("picture", "envs", "race", "replay")
RACE_CONTROLLERS = ["const:0.27", "const:best", "pd", "agents/pretrained/ppo-FluidRoll-v0.zip"]


def picture(figures: str = FIGURES) -> str:
    """The robot under 0.24 mN·m from rest, at the frame where the core is farthest forward."""
    from PIL import Image

    env = gym.make("FluidRoll-v0", render_mode="rgb_array", reset_noise_scale=0.0)
    env.reset(seed=0)
    best, frame = 0.0, None
    for _ in range(150):
        _, _, _, _, info = env.step(np.array([0.24 / 0.4], dtype=np.float32))
        forward = -np.sin(info["theta"] + info["gamma"])  # the core's forward offset over r
        if forward > best:
            best, frame = forward, env.render()
    env.close()
    path = os.path.join(figures, "fluidroll.png")
    atomic_save(lambda tmp: Image.fromarray(frame).save(tmp, format="PNG", optimize=True), path, suffix=".png")
    return path


def envs(figures: str = FIGURES) -> list[str]:
    """One GIF per registered id: the task's showcase controller (``Task.showcase``) on env.reset(seed=0)."""
    from fluidroll_env.studies.recording import record_episode
    from fluidroll_env.studies.video import controller_frames, write_gif

    paths = []
    for env_id, kwargs in ENV_IDS.items():
        recording = record_episode(env_id, [TASKS[kwargs["task"]].showcase], seed=0)
        every = 4
        last = recording.num_frames - 1  # shown too: an episode that ends early ends marked
        frames = (f for k, f in enumerate(controller_frames(recording, 0, size=(360, 240)))
                  if k % every == 0 or k == last)
        path = os.path.join(figures, "envs", f"{env_id}.gif")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        paths.append(write_gif(path, frames, 1.0 / (recording.dt * every), colors=48))
    return paths


def race(figures: str = FIGURES) -> str:
    """The README's race: evaluate.py --video's race.gif, copied into docs/figures."""
    import evaluate

    with tempfile.TemporaryDirectory() as out:
        status = evaluate.main(["--controllers", *RACE_CONTROLLERS, "--video", "--no-plots", "--out", out])
        if status != 0:
            raise SystemExit(status)
        path = os.path.join(figures, "race.gif")
        atomic_save(lambda tmp: shutil.copyfile(os.path.join(out, "videos", "race.gif"), tmp), path, suffix=".gif")
    return path


REPLAY_SHOTS = (
    # file, env id, controllers, env keywords, frame shown, viewport (CSS pixels), device pixel ratio, full page
    ("pit.png", "FluidRollPit-v0", ["pump", "pd"], {}, 300, (1000, 900), 1, True),
    ("hill.png", "FluidRollHill-v0", ["pump", "pd"], {}, 150, (1000, 900), 1, True),
    ("phone.png", "FluidRoll-v0", ["const:0.27", "const:best", "pd"], {}, 100, (390, 844), 2, False),
    ("long.png", "FluidRoll-v0", ["const:0.27", "pd", "zero"], {"max_episode_steps": 45_000}, -1, (1000, 900), 1,
     True),
)
"""The replay page's screenshots: what each shows."""


def _write_bytes(path: str, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)


def replay(figures: str = FIGURES) -> list[str]:
    """Screenshots of replay pages in headless Chromium (`REPLAY_SHOTS`), into ``figures/replay/``."""
    from playwright.sync_api import sync_playwright

    from fluidroll_env.studies.recording import record_episode
    from fluidroll_env.studies.replay import write_replay

    chromium = os.environ.get("FLUIDROLL_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        raise SystemExit("the replay screenshots need Chromium (apt-get install chromium, or set FLUIDROLL_CHROMIUM)")
    folder = os.path.join(figures, "replay")
    os.makedirs(folder, exist_ok=True)
    paths = []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=["--no-sandbox", "--disable-gpu"])
        try:
            for name, env_id, controllers, kwargs, frame, (width, height), ratio, full in REPLAY_SHOTS:
                print(f"{name}: {env_id}, {' '.join(controllers)} ...", flush=True)
                recording = record_episode(env_id, controllers, seed=0, env_kwargs=kwargs)
                page_path = write_replay(recording, os.path.join(tmp, name.replace(".png", ".html")))
                context = browser.new_context(viewport={"width": width, "height": height}, device_scale_factor=ratio)
                page = context.new_page()
                errors = []
                page.on("pageerror", lambda e, errors=errors: errors.append(str(e)))
                t0 = time.perf_counter()
                page.goto("file://" + page_path)
                page.wait_for_selector("body[data-ready]", timeout=60_000)
                print(f"  {recording.num_frames} frames, page {os.path.getsize(page_path) / 1e6:.2f} MB, drawn "
                      f"{time.perf_counter() - t0:.1f} s after it was opened", flush=True)
                problem = page.get_attribute("body", "data-error")
                if problem or errors:
                    raise SystemExit(f"{name}: the page failed: {problem or errors}")
                shown = recording.num_frames - 1 if frame < 0 else frame
                page.eval_on_selector("#scrub", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }",
                                      shown)
                shot = page.screenshot(full_page=full)
                context.close()
                path = os.path.join(folder, name)
                atomic_save(lambda tmp_path, shot=shot: _write_bytes(tmp_path, shot), path, suffix=".png")
                paths.append(path)
        finally:
            browser.close()
    return paths


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Draw the documentation's pictures.")
    p.add_argument("jobs", nargs="*", metavar="JOB", help=f"what to draw, any of {', '.join(JOBS)} (default: all)")
    p.add_argument("--out", default=FIGURES, help="folder of the pictures")
    args = p.parse_args(argv)
    unknown = [job for job in args.jobs if job not in JOBS]
    if unknown:
        p.error(f"unknown {', '.join(unknown)}; choose from {', '.join(JOBS)}")
    jobs = {"picture": picture, "envs": envs, "race": race, "replay": replay}
    out = os.path.abspath(args.out)
    os.chdir(ROOT)  # evaluate.py's agent paths are relative to the repository
    for name in args.jobs or JOBS:
        made = jobs[name](out)
        for path in made if isinstance(made, list) else [made]:
            print(f"{os.path.relpath(path)}: {os.path.getsize(path) / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
