"""The prototype task (``FluidRollPrototype-v0``): the distance task on the robot as it could be built."""

from __future__ import annotations

from ...physics.params import STANDARD_RANDOMIZATION
from .distance import DistanceTask

__all__ = ["PrototypeTask", "PROTOTYPE_SETTINGS", "PROTOTYPE_RANDOMIZATION"]

PROTOTYPE_SETTINGS = {"motor": "dc", "observation": "sensors", "action_delay": 0.025}
"""The env settings of ``FluidRollPrototype-v0``: the DC motor, the sensors, a latency of 25 ms.

The motor and sensor constants keep the defaults of `EnvSettings` (the FAULHABER 0816 K 003 SR
on the screw, an MPU-6050, 16 Hall sensors, 64 encoder counts per screw turn). The latency is
that of a control loop on a small microcontroller plus the driver and the solenoid valves that
switch the flow's direction (about 10–30 ms to switch); the sensors themselves answer within
a millisecond over I²C, so no sensor latency.
"""

PROTOTYPE_RANDOMIZATION = {**STANDARD_RANDOMIZATION, "stall_torque": 0.1, "no_load_speed": 0.1,
                           "action_delay": (0.015, 0.035)}
"""Drawn per episode: the standard ±10 % on the masses, the viscosity and the screw's efficiency,
±10 % on the motor's stall torque and no-load speed (the spread between motors of one type and
of the battery's voltage), and a latency between 15 and 35 ms. The gyro's bias is drawn per
episode in any case (``gyro_bias``)."""


class PrototypeTask(DistanceTask):
    """Roll as far as possible in 4 s, on the prototype: a DC motor with a speed limit, a control loop
    with latency, sensors with noise, bias and quantisation, ±10 % physics (docs/prototype.md).

    The task itself is the distance task: reward terms ``distance`` (R Δθ, m) and ``control``,
    never terminates, the same metrics. What differs is the env it is registered with
    (`PROTOTYPE_SETTINGS`, `PROTOTYPE_RANDOMIZATION`): the policy sees the sensor observation,
    not the state, and its commands are voltages that act 15–35 ms later. With the DC motor, the
    benchmark adds the electrical energy and the energy per metre rolled to the metrics.

    Classical baseline: the distance task's, φ* = ``target`` (rad), on the state estimated from
    the sensors (``pd``, ``pd-estimator``) or read from them directly (``pd-raw``). Latency asks
    for a softer law than the ideal model's: the gains were chosen on a grid (φ* −1.7…−1.9 rad,
    K_p 1.5–6 mN·m/rad, K_d 0.03–0.3 mN·m·s/rad) over the tuning episodes 1 000–1 019, not the
    benchmark's: φ* = −1.7 rad with K_p = 2, K_d = 0.2 on the true state and on the estimate
    (mean return 6.60 and 6.59 m there, against 6.42 and 6.30 m with the distance task's gains),
    and K_p = 2, K_d = 0.03 on the raw sensors (6.37 m, against 6.09 m), whose Hall angle,
    differenced, is too coarse a rate for a larger K_d.
    """

    name = "prototype"
    baseline_gains = {"target": -1.7}
    inner_gains = {"state": {"kp_mNm": 2.0, "kd_mNm": 0.2}, "estimator": {"kp_mNm": 2.0, "kd_mNm": 0.2},
                   "raw": {"kp_mNm": 2.0, "kd_mNm": 0.03}}
