"""Benchmark a controller written outside FluidRoll against the built-in ones.

Two controllers written here, with nothing but NumPy and the observation's documented layout
(sin φ, cos φ, θ̇/10, γ̇/10, D_L/L_T, V_L/0.25, s; φ = θ + γ the core's absolute angle):

* `LeanAndHold`, a `Controller` subclass: full torque until the core has swung ``lean`` rad
  ahead of the bottom of the pipe, then a proportional law that holds it there;
* `half_torque`, a plain function ``obs -> action``: a constant half of ``max_torque``.

From the command line (any file or importable module works the same way)::

    python evaluate.py --controllers examples/custom_controller.py:LeanAndHold \\
        examples/custom_controller.py:half_torque pd const:best --episodes 20

or run this file, which does the same through the Python API::

    python examples/custom_controller.py
"""

from __future__ import annotations

import math

import numpy as np

from fluidroll_env.control import Controller


class LeanAndHold(Controller):
    """Full torque until φ ≤ −``lean``, then T_m = ``gain`` (φ + ``lean``) + ``damping`` φ̇, clipped.

    ``act`` returns the action, the motor torque as a fraction of ``max_torque`` in [−1, 1].
    """

    name = "lean-and-hold"

    def __init__(self, lean: float = 1.5, gain: float = 3.0, damping: float = 0.3):
        super().__init__()
        self.lean, self.gain, self.damping = lean, gain, damping
        self.holding = False

    def reset(self, env) -> None:
        super().reset(env)  # reads dt and max_torque
        self.holding = False

    def act(self, obs, info):
        phi = math.atan2(obs[0], obs[1])
        phi_rate = 10.0 * (obs[2] + obs[3])  # θ̇ + γ̇ in rad/s
        self.holding = self.holding or phi <= -self.lean
        if not self.holding:
            return np.ones(1, dtype=np.float32)
        action = self.gain * (phi + self.lean) + self.damping * phi_rate
        return np.array([np.clip(action, -1.0, 1.0)], dtype=np.float32)


def half_torque(obs):
    """A policy as a plain function: half of ``max_torque``, whatever the observation."""
    return 0.5


if __name__ == "__main__":
    from fluidroll_env.studies.evaluation import evaluate, markdown_table

    results = evaluate("FluidRoll-v0", [LeanAndHold(), half_torque, "pd", "const:best"], episodes=5, progress=False)
    print(markdown_table(results), end="")
