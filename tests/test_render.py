"""Rendering of FluidRoll-v0: rgb_array frames, headless human mode, and pygame only on demand."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env


def test_rgb_array_frames(make_env):
    """rgb_array mode returns (H, W, 3) uint8 frames of a fixed size that change as the robot moves."""
    env = make_env(render_mode="rgb_array")
    env.reset(options={"state": {}})
    first = env.render()
    assert isinstance(first, np.ndarray) and first.dtype == np.uint8
    assert first.ndim == 3 and first.shape[2] == 3 and first.shape[0] > 0 and first.shape[1] > 0
    assert first.std() > 0  # not a blank image
    assert np.array_equal(env.render(), first)  # drawing the same state twice gives the same frame
    previous = first
    for _ in range(5):
        env.step(np.ones(1, dtype=np.float32))
        frame = env.render()
        assert frame.shape == first.shape and frame.dtype == np.uint8
        assert not np.array_equal(frame, previous)
        previous = frame


def test_human_mode_headless(make_env, monkeypatch):
    """human mode draws into a window (SDL's dummy driver, no display needed) on reset and every step."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    size = make_env(render_mode="rgb_array")
    size.reset(seed=0)
    height, width, _ = size.render().shape
    env = make_env(render_mode="human")
    env.reset(seed=0)
    import pygame

    surface = pygame.display.get_surface()
    assert surface is not None and surface.get_size() == (width, height)
    for _ in range(3):
        result = env.step(np.array([0.5], dtype=np.float32))
        assert result[0].shape == (7,)
    assert env.render() is None
    env.close()
    assert pygame.display.get_surface() is None


@pytest.mark.parametrize("method", ["pickle", "deepcopy"])
def test_copy_after_rendering(method, make_env):
    """An env that has rendered still pickles and deep-copies, and the copy continues identically and renders."""
    env = make_env(render_mode="rgb_array", reset_noise_scale=0.05)
    env.reset(seed=1)
    for _ in range(10):
        env.step(np.array([0.8], dtype=np.float32))
    env.render()
    twin = pickle.loads(pickle.dumps(env)) if method == "pickle" else copy.deepcopy(env)
    for _ in range(10):
        a = env.step(np.array([-0.3], dtype=np.float32))
        b = twin.step(np.array([-0.3], dtype=np.float32))
        assert a[0].tobytes() == b[0].tobytes() and a[1:4] == b[1:4] and a[4] == b[4]
    assert np.array_equal(twin.render(), env.render())
    twin.close()


def test_pygame_not_imported_without_rendering():
    """Importing fluidroll_env, making, resetting and stepping the env without a render mode never imports pygame."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "import fluidroll_env\n"
        "import gymnasium as gym\n"
        "assert 'pygame' not in sys.modules, 'imported by import fluidroll_env'\n"
        "env = gym.make('FluidRoll-v0')\n"
        "env.reset(seed=0)\n"
        "for _ in range(5):\n"
        "    env.step(np.array([0.5], dtype=np.float32))\n"
        "env.close()\n"
        "assert 'pygame' not in sys.modules, 'imported by stepping'\n"
        "print('ok')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stdout + result.stderr


def test_render_mode_is_validated():
    """An unsupported render mode is rejected, and both documented modes are listed in the metadata."""
    assert set(gym.make("FluidRoll-v0").metadata["render_modes"]) == {"human", "rgb_array"}
    with pytest.raises(ValueError):
        fluidroll_env.FluidRollEnv(render_mode="ansi")
