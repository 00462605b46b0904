"""``pump``: the classical answer to terrain, an energy-pumping law on the core's angle.

On slopes steeper than the static limit (10.0° with Table I, docs/model.md §11) holding the
core forward is not enough; a robot gets up them with momentum, and out of a well by rocking:
leaning the core towards the direction of motion on every swing feeds energy in, as a child
pumps a swing. This law does that until the robot's energy suffices for the climb ahead, then
commits to a side and holds its energy there.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.observation import GAMMA_DOT_SCALE, THETA_DOT_SCALE
from .pd import PDController

__all__ = ["PumpController"]


class PumpController(PDController):
    r"""``pump``: lean the core towards the direction of motion until the energy suffices, then drive out.

    The robot's energy is measured as a height, the reachable height e = h + k v² (m): the
    carrier centre's height h (``info["height"]``) plus the height its speed v = R θ̇ along the
    path could buy, k = ½ (M_b + I_b/R² + m_c) / ((M_b + m') g) (0.079 m per (m/s)² with Table I).
    The target is e* = ``info["climb_height"]`` + ``margin``, the height the task must reach (the
    pit's rim, the hill's crest; +∞ when the task names none). The angle φ* that the PD inner
    loop of `PDController` holds (same gains, K_p and K_d) is, with ``lean`` in rad:

    * **pumping** while e < e*: φ* = −lean · sign(v), the core in front of the carrier in the
      direction it moves, so that every swing adds energy (with v = 0: towards the goal side,
      forward if the task names none);
    * **committed**, from the first instant with e ≥ e*: the law picks the side, the task's
      ``info["goal_side"]`` if it names one (±1), else the direction of motion then. Moving
      towards that side it holds the energy at e*: φ* = −lean · side · clip((e* − e) / ``band``,
      −1, 1), leaning forward while the energy is short and braking when it is in excess (too
      much speed over a crest lifts the carrier off the ground); moving the other way it leans
      towards the side, φ* = −lean · side, to turn round;
    * back to pumping if, committed and having moved towards its side, the robot rolls back
      with e < e* − ``band`` (the drive was not enough).

    Where the task names a goal side the law starts committed to it: it charges straight
    away. If it rolls back (too short a run-up on the hill), pumping takes it backwards down
    the slope and on across the flat ground behind, until committing turns it round: it has
    backed up far enough to lengthen its run-up.

    The state it reads is ``source``'s, as for `PDController`: on an env that observes its
    sensors (docs/prototype.md) the estimate of its particle filter by default, and with the DC
    motor the torque the law asks for becomes the voltage that gives it. The energy's height h
    is read from ``info``, the map of the terrain the robot rolls on.

    Defaults (``lean`` 1.5 rad, ``margin`` 0.06 m, ``band`` 0.1 m) were chosen on a grid (lean
    1.2, 1.5; margin 0.03–0.1 m; band 0.05–0.2 m) over the seeded episodes 10,000–10,039 of both
    terrain tasks, not on the benchmark's 0–99: there the law leaves the pit in all 40 (4.2 s on
    average) and reaches the hill's goal in 39 of 40, where ``pd`` does in 26.
    """

    name = "pump"

    def __init__(self, lean: float = 1.5, margin: float = 0.06, band: float = 0.1, kp_mNm: float = 4.0,
                 kd_mNm: float = 0.1, source: str = "auto"):
        super().__init__(kp_mNm=kp_mNm, kd_mNm=kd_mNm, source=source)
        for label, value, low in (("lean", lean, 0.0), ("band", band, 0.0), ("margin", margin, -math.inf)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > low):
                raise ValueError(f"pump {label} must be a finite number{'' if low == -math.inf else ' > 0'}, "
                                 f"got {value!r}")
        if lean > math.pi / 2:
            raise ValueError(f"pump lean must be at most π/2 rad (the core level with the centre), got {lean!r}")
        self.lean, self.margin, self.band = float(lean), float(margin), float(band)
        self.side = 0
        self.advanced = False
        self.gain = 0.0
        self.commits = 0

    def reset(self, env) -> None:
        super().reset(env)
        p = env.unwrapped.params
        mass = p.body_mass + p.body_inertia / p.body_radius**2 + p.core_mass
        self.gain = 0.5 * mass / ((p.body_mass + p.apparent_core_mass) * p.gravity)
        self.side = 0
        self.advanced = False
        self.started = False

    def lean_angle(self, obs: np.ndarray, info: dict) -> float:
        """φ* (rad) for the current observation and info (updates the pumping / committed phase)."""
        speed = float(obs[2]) * THETA_DOT_SCALE * self.radius
        energy = float(info["height"]) + self.gain * speed * speed
        target = float(info.get("climb_height", math.inf)) + self.margin
        goal = int(np.sign(info.get("goal_side", 0)))
        moving = int(np.sign(speed))
        if not self.started:  # a named goal side: first try the direct way
            self.started = True
            self.side, self.advanced = goal, False
        if self.side == 0 and energy >= target:
            self.side = goal or moving or 1
            self.advanced = False
            self.commits += 1
        elif self.side != 0:
            self.advanced = self.advanced or moving == self.side
            if self.advanced and moving == -self.side and energy < target - self.band:
                self.side = 0  # it rolled back: pump again
        if self.side == 0:
            return -self.lean * (moving or goal or 1)
        if moving != self.side:  # still rolling the wrong way: brake and turn round
            return -self.lean * self.side
        return -self.lean * self.side * float(np.clip((target - energy) / self.band, -1.0, 1.0))

    def law_torque(self, state: np.ndarray, info: dict) -> float:
        """The pumping law's torque (N·m, before clipping): the PD inner loop towards `lean_angle`."""
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        phi = math.atan2(state[0], state[1])
        phi_dot = state[2] * THETA_DOT_SCALE + state[3] * GAMMA_DOT_SCALE
        return float(self.kp * (phi - self.lean_angle(state, info)) + self.kd * phi_dot)

    def details(self) -> dict:
        return {"lean_rad": self.lean, "margin_m": self.margin, "band_m": self.band, "kp_mNm_per_rad": self.kp * 1e3,
                "kd_mNm_s_per_rad": self.kd * 1e3, "commits": self.commits, "source": self.source}
