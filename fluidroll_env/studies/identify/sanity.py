"""Checks of scale on measured runs before a fit: torques, time steps and channels in the wrong unit.

A unit mistake (mN·m under the N·m column, milliseconds as seconds, millimetres as metres, degrees as
radians) makes every number of a file wrong by a fixed factor; a fit of such a file runs, converges
somewhere and says nothing. `check_scales` compares each run with what the robot can do: torques with the
motor's limit (`EnvSettings.max_torque`, 0.4 mN·m), time steps with the control period
(`EnvSettings.dt`, 0.02 s), the rod position with the stroke L_T. Where the factor is certain (a time step
of seconds, a rod far outside its stroke, torques a hundred times the motor's limit that are plausible in
mN·m) the run is refused; where it is only likely, a warning names the mistake. `check_magnitudes`
compares each measured channel's excursion with the simulation's at the starting parameters and warns
where their ratio is one of the usual unit factors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ...physics.params import FluidRollParams
from ...physics.settings import EnvSettings
from .measurements import CHANNELS, MeasurementError, Run

__all__ = ["MOTOR_LIMIT", "CONTROL_PERIOD", "check_scales", "check_magnitudes", "UNIT_FACTORS"]

MOTOR_LIMIT = EnvSettings().max_torque
"""The motor's torque at full command (N·m): measured torques far above it are a unit mistake."""

CONTROL_PERIOD = EnvSettings().dt
"""The environments' control period (s): measured time steps far from it are suspicious."""

UNIT_FACTORS = {"degrees instead of radians": 180.0 / math.pi, "milli-units (mrad, mm) instead of the unit": 1e3,
                "revolutions per minute instead of rad/s": 60.0 / (2.0 * math.pi)}
"""Factors by which a channel in a wrong unit is larger than in its own, and the mistake each suggests."""

_RATES = ("theta_dot", "gamma_dot")


def _where(run: Run) -> str:
    return f"run {run.name!r}" + (f" of {run.source}" if run.source else "")


def check_scales(runs: Sequence[Run], params: FluidRollParams) -> list[str]:
    """Warnings for likely unit mistakes in ``runs``; raises `MeasurementError` for certain ones."""
    out = []
    for run in runs:
        where = _where(run)
        peak = float(np.max(np.abs(run.torque)))
        ratio = peak / MOTOR_LIMIT
        if ratio > 100.0 and peak * 1e-3 <= 10.0 * MOTOR_LIMIT:
            raise MeasurementError(
                f"{where}: torque: the largest |torque| {peak:.4g} N·m is {ratio:.0f} times the motor's limit "
                f"{MOTOR_LIMIT:g} N·m; the values look like mN·m: name the column torque_mNm (or divide by 1000)")
        if ratio > 10.0:
            out.append(f"{where}: the largest |torque| {peak:.4g} N·m is {ratio:.0f} times the motor's limit "
                       f"{MOTOR_LIMIT:g} N·m: are the values in mN·m (column torque_mNm)?")
        elif 0.0 < peak < 1e-3 * MOTOR_LIMIT:
            out.append(f"{where}: the largest |torque| {peak:.4g} N·m is {MOTOR_LIMIT / peak:.0f} times below the "
                       f"motor's limit {MOTOR_LIMIT:g} N·m: were N·m values written in a torque_mNm column?")
        step = float(np.median(np.diff(run.time)))
        if step >= 1.0:
            raise MeasurementError(
                f"{where}: time: the median time step is {step:.4g} s, {step / CONTROL_PERIOD:.0f} times the control "
                f"period {CONTROL_PERIOD:g} s; the time stamps look like milliseconds: give them in seconds "
                "(divide by 1000)")
        if step > 10.0 * CONTROL_PERIOD:
            out.append(f"{where}: the median time step {step:.4g} s is {step / CONTROL_PERIOD:.0f} times the control "
                       f"period {CONTROL_PERIOD:g} s: are the time stamps in seconds?")
        elif step < 1e-3 * CONTROL_PERIOD:
            out.append(f"{where}: the median time step {step:.4g} s is {CONTROL_PERIOD / step:.0f} times below the "
                       f"control period {CONTROL_PERIOD:g} s: are the time stamps in seconds (not minutes)?")
        rod = run.measured.get("rod_position")
        if rod is not None and np.isfinite(rod).any():
            stroke = params.stroke_length
            top = float(np.nanmax(np.abs(rod)))
            if top > 10.0 * stroke:
                raise MeasurementError(
                    f"{where}: rod_position: values up to {top:.4g} m, {top / stroke:.0f} times the stroke "
                    f"L_T = {stroke:g} m the rod moves within; "
                    + ("they look like millimetres: give metres (divide by 1000)" if top * 1e-3 <= 2.0 * stroke
                       else "check the unit (m)"))
            if top > 2.0 * stroke:
                out.append(f"{where}: rod_position reaches {top:.4g} m, {top / stroke:.2g} times the stroke "
                           f"L_T = {stroke:g} m: check its unit (m) and the stroke_length parameter")
    return out


def _excursion(values: np.ndarray) -> float:
    v = values[np.isfinite(values)]
    return float(np.sqrt(np.mean((v - v[0]) ** 2))) if v.size > 1 else 0.0


def check_magnitudes(observations, start_traces, noise_floor: float = 5.0) -> list[str]:
    """Warnings for channels whose excursion from their first sample is a usual unit factor (`UNIT_FACTORS`,
    within a factor 2) times the simulation's at the starting parameters; channels whose excursion is within
    ``noise_floor`` noise levels of nothing are not judged."""
    measured: dict[str, list[float]] = {}
    simulated: dict[str, list[float]] = {}
    for o, t in zip(observations, start_traces):
        if _excursion(o.values) <= noise_floor * float(np.median(o.sigma)):
            continue
        measured.setdefault(o.channel, []).append(_excursion(o.values))
        simulated.setdefault(o.channel, []).append(_excursion(t))
    out = []
    for c, values in measured.items():
        m, s = float(np.median(values)), float(np.median(simulated[c]))
        if s <= 0.0:
            continue
        for mistake, factor in UNIT_FACTORS.items():
            if "per minute" in mistake and c not in _RATES:
                continue
            for ratio, word in ((m / s, mistake), (s / m, None)):
                if abs(math.log(ratio / factor)) < math.log(2.0):
                    if word is None:
                        out.append(f"{c} moves {factor:.3g} times less than the simulation at the starting "
                                   f"parameters: is it in {CHANNELS[c].unit} (and not in a unit {factor:.3g} times "
                                   "larger)?")
                    else:
                        out.append(f"{c} moves {ratio:.3g} times more than the simulation at the starting parameters: "
                                   f"likely {word} (the column's unit is {CHANNELS[c].unit})")
    return out
