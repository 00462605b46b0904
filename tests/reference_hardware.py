"""An independent reference of the prototype's actuator: action latency and the DC motor, with scipy.

It shares nothing with the package: the rolling body and the fluid come from ``reference.py``
(a plain transcription of the model), the motor is transcribed here from the documentation
(docs/prototype.md) as an ODE of its own, and everything is integrated with
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-12):

* the command acting at time t is the one issued at the latest control instant ≤ t − delay
  (zero before the episode), so the integration is split at the instants the command changes;
* the DC motor: T = T_stall (v − ω/ω_0) with ω = (2π/ℓ) s V_L, the screw's speed in the stroke
  direction; v = |u|, or v' = (|u| − v)/τ with a lag; the rod V̇_L = s k_rod T; the pressure
  P_cl = 2π η T/(ℓ A_cl); the valves send the flow in the direction of sign(u);
* the electrical energy E' = ω_0 v T and the mechanical work W' = T ω are integrated as states;
* stroke reversals are solve_ivp events on D_L, with the reset applied there.
"""

from __future__ import annotations

import math

import numpy as np
from reference import body_rhs, symbols
from scipy.integrate import solve_ivp


def _rhs(t, y, command, stroke, c, motor):
    k_rod = 2.0 * math.pi * c["eta"] / (c["m_L"] * c["lead"] * (1.0 + c["mu_L"]))
    sign_u = 1.0 if command >= 0 else -1.0
    if motor["kind"] == "torque":
        torque = abs(command) * motor["max_torque"]
        v = 0.0
        dv = 0.0
    else:
        v = y[6] if motor["tau"] > 0 else abs(command)
        dv = (abs(command) - v) / motor["tau"] if motor["tau"] > 0 else 0.0
        omega = 2.0 * math.pi * stroke * y[5] / c["lead"]
        torque = motor["stall"] * (v - omega / motor["omega0"])
    body = body_rhs(y, torque, sign_u, stroke, c)
    omega = 2.0 * math.pi * stroke * y[5] / c["lead"]
    return [*body, y[5], stroke * k_rod * torque, dv, motor.get("omega0", 0.0) * v * torque, torque * omega]


def _run(y, stroke, command, t0, t1, c, motor):
    while t1 - t0 > 1e-15:
        def event(t, z, *a, end=c["L_T"] if stroke > 0 else 0.0):
            return z[4] - end

        event.terminal = True
        event.direction = 1 if stroke > 0 else -1
        sol = solve_ivp(_rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-13,
                        args=(command, stroke, c, motor), events=event)
        y = sol.y[:, -1].copy()
        if sol.status == 1 and len(sol.t_events[0]) > 0:
            t0 = sol.t_events[0][0]
            y = sol.y_events[0][0].copy()
            y[4] = c["L_T"] if stroke > 0 else 0.0
            y[5] = 0.0
            stroke = -stroke
        else:
            t0 = t1
    return y, stroke


def simulate(commands, dt=0.02, delay=0.0, motor="torque", max_torque=0.4e-3, stall=None, omega0=480.0,
             tau=0.0, x0=None, **overrides):
    """Reference trajectory under the actions ``commands`` (one per control step, in [−1, 1]).

    Returns the (n+1, 9) states (θ, θ̇, γ, γ̇, D_L, V_L, v, E, W) at the control instants and
    the final stroke; E and W are the electrical energy and mechanical work since the start (J).
    """
    c = symbols(**overrides)
    spec = {"kind": motor, "max_torque": max_torque, "stall": max_torque if stall is None else stall,
            "omega0": omega0, "tau": tau}
    y = np.zeros(9)
    if x0 is not None:
        y[:len(x0)] = x0
    stroke = 1.0
    out = [y.copy()]
    steps = len(commands)
    for k in range(steps):
        start, end = k * dt, (k + 1) * dt
        cuts = [start]
        for j in range(-5, steps):  # the instants the acting command changes, j dt + delay
            moment = j * dt + delay
            if start + 1e-12 < moment < end - 1e-12:
                cuts.append(moment)
        cuts.append(end)
        for a, b in zip(cuts[:-1], cuts[1:]):
            issued = math.floor((0.5 * (a + b) - delay) / dt + 1e-9)
            command = float(commands[issued]) if issued >= 0 else 0.0
            y, stroke = _run(y, stroke, command, a, b, c, spec)
        out.append(y.copy())
    return np.array(out), stroke
