"""Playing by hand: keyboard torque through real pygame events, headless (SDL's dummy video driver)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pygame = pytest.importorskip("pygame")

from fluidroll_env.envs.play import CRITICAL_TORQUE_MNM, Player  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def player(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    p = Player("FluidRoll-v0", torque_mNm=0.24, seed=0, fps=100_000)
    yield p
    p.close()


def press(key, mod=0):
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=mod))


def release(key):
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=key, mod=0))


def test_keys_drive_the_motor(player):
    """Held arrows drive at ± the chosen torque, Up/Down (Shift: finer) change it, C cruises, R restarts."""
    def torque_after_tick() -> float:
        player.tick()
        return player.info["motor_torque"] * 1e3

    assert torque_after_tick() == 0.0
    press(pygame.K_RIGHT)
    assert torque_after_tick() == pytest.approx(0.24)
    press(pygame.K_UP)
    press(pygame.K_UP)
    assert torque_after_tick() == pytest.approx(0.26)
    release(pygame.K_RIGHT)
    press(pygame.K_a)
    assert torque_after_tick() == pytest.approx(-0.26)
    press(pygame.K_DOWN, mod=pygame.KMOD_SHIFT)
    assert torque_after_tick() == pytest.approx(-0.259)
    release(pygame.K_a)
    assert torque_after_tick() == 0.0
    press(pygame.K_c)
    assert torque_after_tick() == pytest.approx(0.259)
    for _ in range(60):
        press(pygame.K_UP)
    assert torque_after_tick() == pytest.approx(0.4)  # never beyond the env's max_torque
    assert player.info["time"] == pytest.approx(8 * 0.02)  # one step per tick
    press(pygame.K_r)
    player.tick()
    assert player.info["time"] == pytest.approx(0.02)  # a new episode, one step in
    window = pygame.surfarray.array3d(pygame.display.get_surface())
    assert window.shape[:2] == (600, 496) and window.std() > 10  # the picture and the panel under it
    press(pygame.K_ESCAPE)
    player.tick()
    assert not player.running


@pytest.mark.parametrize("torque, distance, swings", [(0.24, 5.9365, True), (0.25, 3.5200, False)])
def test_cruising_either_side_of_the_critical_torque(player, torque, distance, swings):
    """Cruising from the paper's rest state reproduces docs/model.md §10: at 0.24 mN·m the core swings and the
    carrier rolls 5.9365 m in 4 s, at 0.25 mN·m the core circulates and it rolls 3.5200 m."""
    for _ in range(round((torque - 0.24) / 0.001)):
        press(pygame.K_UP, mod=pygame.KMOD_SHIFT)
    press(pygame.K_c)
    while not player.over:
        player.tick()
    (episode,) = player.episodes
    assert episode.seconds == pytest.approx(4.0)
    assert episode.distance == pytest.approx(distance, abs=5e-4)  # the reference has 4 decimals (measured: 5e-5)
    assert (episode.passes == 0) is swings


def test_the_critical_torque_shown_is_the_models(constant_run):
    """The bar's critical torque separates swing from circulation from rest (just below: no pass over the top)."""
    below = constant_run((CRITICAL_TORQUE_MNM - 3e-4) * 1e-3)
    above = constant_run((CRITICAL_TORQUE_MNM + 3e-4) * 1e-3)
    assert below["circulations"][-1] == 0 and above["circulations"][-1] > 0


def test_command_line(monkeypatch):
    """python -m fluidroll_env.play runs headless for a few steps; bad input is one line and exit status 2."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    ok = subprocess.run([sys.executable, "-m", "fluidroll_env.play", "--max-steps", "3", "--fps", "1000"],
                        capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert ok.returncode == 0, ok.stderr
    for args, message in ((["--torque", "0.5"], "torque must lie in (0, 0.4] mN·m"),
                          (["--env", "CartPole-v1"], "not a FluidRoll environment")):
        bad = subprocess.run([sys.executable, "-m", "fluidroll_env.play", *args], capture_output=True, text=True,
                             timeout=300, cwd=ROOT, env=env)
        assert bad.returncode == 2 and bad.stderr.startswith("play: error:") and message in bad.stderr, bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1
