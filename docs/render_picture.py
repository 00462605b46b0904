"""Render the picture at the top of the README: FluidRoll-v0 under 0.24 mN·m, core farthest forward.

    python docs/render_picture.py docs/figures/fluidroll.png
"""

import sys

import gymnasium as gym
import numpy as np

import fluidroll_env  # noqa: F401
from fluidroll_env.util.atomic import atomic_save


def main(path: str) -> None:
    env = gym.make("FluidRoll-v0", render_mode="rgb_array", reset_noise_scale=0.0)
    env.reset(seed=0)
    best, frame = 0.0, None
    for _ in range(150):
        _, _, _, _, info = env.step(np.array([0.24 / 0.4], dtype=np.float32))
        forward = -np.sin(info["theta"] + info["gamma"])  # the core's forward offset over r
        if forward > best:
            best, frame = forward, env.render()
    import matplotlib.pyplot as plt

    atomic_save(lambda tmp: plt.imsave(tmp, frame, format="png"), path)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/figures/fluidroll.png")
