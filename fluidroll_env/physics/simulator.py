"""The batched simulator: N robots stepped together through the compiled integrator.

`FluidRollSimulator` owns the whole state of N robots (physical state, parameters, terrain,
clock, counters, and the task variables of whoever drives it), steps them under zero-order-hold
torques, and can `snapshot`, `restore` and `clone` that state, so that planners and
estimators step exact copies of an episode without a private copy of the simulator. It
knows nothing of tasks, rewards or observations: the env layer builds those on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .diagnostics import D_UPPER, DIAGNOSTICS, NO_DIAGNOSTICS, fill_diagnostics, write_diagnostics
from .direct_call import compiled_entry, fixed_array
from .dynamics import (
    GAMMA,
    GAMMA_DOT,
    HORIZONTAL_POSITION,
    KERNEL_OPTIONS,
    ROD_POSITION,
    ROD_VELOCITY,
    STROKE,
    THETA,
    THETA_DOT,
    rest_state,
)
from .hardware_state import DC_MOTOR, SENSORS, HardwareSnapshot, HardwareState, step_rows_hardware
from .integrate import (
    FAILED,
    LOST_CONTACT,
    advance_level,
    advance_one,
    level_end_force,
    resolved_method,
    run_rows,
    step_failed,
    takes_level_path,
)
from .kernel_parameters import P_BODY_RADIUS, kernel_parameters, params_matrix
from .params import FluidRollParams
from .robot_terrains import RobotTerrains, padded
from .settings import EnvSettings
from .terrain import Terrain

__all__ = ["FluidRollSimulator", "Snapshot", "DIAGNOSTICS"]


@njit(**KERNEL_OPTIONS)
def _step_rows(states, actions, params, terrains, passes, prev_theta, time, circulations, motor_torque, normal,
               diagnostics, max_torque, dt, report, method, h_max, rtol, atol):
    """One control step of every robot, with its bookkeeping (the simulator's inner loop); with ``report``,
    each robot's `DIAGNOSTICS` row into ``diagnostics`` right after its step.

    A robot on the flat plane stepped by RK4 (the common case) takes the hot path: its state in
    registers through `advance_level`, its end's normal force from `level_end_force` and its
    diagnostics written here; every other robot goes through `advance_one`. Both compute the
    same numbers the same way.
    """
    end_normal = np.empty(1)
    for i in range(states.shape[0]):
        th0 = states[i, THETA]
        prev_theta[i] = th0
        torque = actions[i] * max_torque
        motor_torque[i] = torque
        p = params[i]
        if not takes_level_path(resolved_method(method, p), terrains[i]):
            k = advance_one(states[i], torque, dt, p, terrains[i], method, h_max, rtol, atol, end_normal, report)
            normal[i] = end_normal[0]
            passes[i] = k
            if k >= 0:  # a failed step is undone: the clock and the counter stay
                time[i] += dt
                circulations[i] += k
            if report:
                write_diagnostics(i, states, params, terrains, time, motor_torque, normal, diagnostics[i])
            continue
        th, thd, ga, gad, x, d, v, s, k, remaining = advance_level(
            th0, states[i, THETA_DOT], states[i, GAMMA], states[i, GAMMA_DOT], states[i, HORIZONTAL_POSITION],
            states[i, ROD_POSITION], states[i, ROD_VELOCITY], states[i, STROKE], torque, dt, p, h_max)
        normal[i] = math.nan
        if step_failed(th, thd, ga, gad, x, remaining):  # undone: the state, the clock and the counter stay
            passes[i] = FAILED
            if report:
                write_diagnostics(i, states, params, terrains, time, motor_torque, normal, diagnostics[i])
            continue
        states[i, THETA] = th
        states[i, THETA_DOT] = thd
        states[i, GAMMA] = ga
        states[i, GAMMA_DOT] = gad
        states[i, ROD_POSITION] = d
        states[i, ROD_VELOCITY] = v
        states[i, STROKE] = s
        states[i, HORIZONTAL_POSITION] = x
        passes[i] = k
        time[i] += dt
        circulations[i] += k
        if report:  # `write_diagnostics` on the flat plane (h = 0, α = 0), from the registers
            force, cos_phi = level_end_force(th, thd, ga, gad, v, s, torque, p)
            normal[i] = force
            fill_diagnostics(diagnostics[i], th, thd, ga, gad, d, v, s, p[P_BODY_RADIUS] * th, x, 0.0, 0.0, force,
                             time[i], torque, cos_phi)


@njit(**KERNEL_OPTIONS)
def _diagnostics_rows(rows, states, params, terrains, time, torques, normal, out):
    for i in rows:
        write_diagnostics(i, states, params, terrains, time, torques, normal, out[i])


@dataclass(frozen=True)
class Snapshot:
    """A copy of the whole state of some robots of a `FluidRollSimulator`, one row per robot.

    ``states`` (n, 8) physical state in the column order of `dynamics`; ``time`` (n,) s since
    the episode started; ``motor_torque`` (n,) N·m of the last step; ``circulations`` (n,)
    passes over the top; ``task_state`` (n, k) the task variables; ``param_matrix`` (n, K) and
    ``row_params`` the parameters of each robot (they differ under domain randomisation);
    ``terrain_rows`` (n, width) and ``row_terrains`` the terrain of each robot (tasks may draw
    one per episode); ``normal_force`` (n,) N at the end of the last step where the step
    computed it (NaN: computed when asked, docs/model.md §11); ``hardware`` the prototype's
    hardware state (delay line, motor lag, sensor readings and noise generator;
    `HardwareSnapshot`), or None when the simulator has none.
    """

    states: np.ndarray
    time: np.ndarray
    motor_torque: np.ndarray
    circulations: np.ndarray
    task_state: np.ndarray
    param_matrix: np.ndarray
    terrain_rows: np.ndarray
    normal_force: np.ndarray
    row_params: tuple
    row_terrains: tuple
    hardware: HardwareSnapshot | None = None

    _ARRAYS = ("states", "time", "motor_torque", "circulations", "task_state", "param_matrix", "terrain_rows",
               "normal_force")
    _STATE = _ARRAYS[:-1]  # what `key` identifies: the normal force follows from the rest

    def __len__(self) -> int:
        return self.states.shape[0]

    def take(self, index) -> Snapshot:
        """The rows ``index`` (integers), e.g. an episode's start repeated for a population of plans."""
        index = np.asarray(index, dtype=np.int64).reshape(-1)
        hardware = None if self.hardware is None else self.hardware.take(index)
        return Snapshot(*(getattr(self, f)[index] for f in self._ARRAYS), tuple(self.row_params[i] for i in index),
                        tuple(self.row_terrains[i] for i in index), hardware)

    @classmethod
    def concatenate(cls, parts) -> Snapshot:
        """The rows of several snapshots, one after the other."""
        parts = list(parts)
        width = max(p.terrain_rows.shape[1] for p in parts)
        arrays = [np.concatenate([padded(p.terrain_rows, width) if f == "terrain_rows" else getattr(p, f)
                                  for p in parts]) for f in cls._ARRAYS]
        with_hardware = {p.hardware is not None for p in parts}
        if len(with_hardware) > 1:
            raise ValueError("cannot concatenate snapshots with and without hardware state")
        hardware = HardwareSnapshot.concatenate([p.hardware for p in parts]) if with_hardware == {True} else None
        return cls(*arrays, tuple(params for p in parts for params in p.row_params),
                   tuple(t for p in parts for t in p.row_terrains), hardware)

    def key(self, row: int = 0) -> bytes:
        """Bytes that identify row ``row``'s full state (a plan from it is valid for exactly that state)."""
        key = b"".join(np.ascontiguousarray(getattr(self, f)[row]).tobytes() for f in self._STATE)
        return key if self.hardware is None else key + self.hardware.key(row)


class FluidRollSimulator:
    """N fluid-actuated rolling robots, stepped together under zero-order-hold torques.

    Args:
        num_robots: batch size N.
        params: the nominal `FluidRollParams` (or a mapping of field overrides), shared by all
            robots until `set_row_params` gives one robot its own (domain randomisation).
        settings: the `EnvSettings` (control step, torque scale, integrator, terrain, hardware, ...);
            the terrain of ``settings`` is every robot's until `set_row_terrain` gives one its own.
        task_state_size: number of per-robot task variables the simulator stores for its driver.
        hardware: keep the prototype's hardware state (`HardwareState`: latency, DC motor,
            sensors) and step through it; default: when ``settings.uses_hardware``. With it
            off the simulator is exactly the paper's model.

    Attributes (arrays with one row per robot): ``states`` (N, 8) float64 in the column
    order of `fluidroll_env.physics.dynamics` (the last column is X, the centre's horizontal
    position, m); ``time`` (s); ``motor_torque`` (N·m) of the last step; ``circulations``, passes
    over the top since the episode started; ``prev_theta``, θ before the last step (rad);
    ``task_state`` (N, k), the task variables; ``terrain_rows`` (N, width), the kernel rows of
    each robot's terrain; ``lost_contact``, the robots whose last step was refused because the
    carrier would have left the ground (docs/model.md §11); ``hardware``, the `HardwareState` or
    None. ``settings`` may be replaced by another `EnvSettings` between steps.
    """

    def __init__(self, num_robots: int, params=None, settings: EnvSettings | None = None, task_state_size: int = 0,
                 hardware: bool | None = None):
        if isinstance(num_robots, bool) or not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_robots!r}")
        n = self.num_robots = int(num_robots)
        self.params = FluidRollParams.coerce(params)
        self.settings = settings if settings is not None else EnvSettings()
        if not isinstance(self.settings, EnvSettings):
            raise ValueError(f"settings must be an EnvSettings, got {self.settings!r}")
        self._scalars_of = None  # the settings `_step_scalars` were computed from
        self._checked_block = None  # the last diagnostics block `step` checked (shape and layout)
        self.row_params = [self.params] * n
        self._param_matrix = np.array(params_matrix(self.params, n))  # writable: randomisation edits rows
        self._radius = self._param_matrix[:, P_BODY_RADIUS]
        terrain = self.settings.terrain
        terrain.check_radius(self.params.body_radius)
        self.terrains = RobotTerrains(n, terrain)
        self._states = rest_state(n)
        self._time = np.zeros(n)
        self._motor_torque = np.zeros(n)
        self._circulations = np.zeros(n, dtype=np.int64)
        self._prev_theta = np.zeros(n)
        self.task_state = np.zeros((n, int(task_state_size)))
        self._passes = np.zeros(n, dtype=np.int64)
        self._no_passes = np.zeros(n, dtype=np.int64)  # `step`'s comparand: an array compares faster than 0
        self._normal_force = np.full(n, np.nan)  # N at the end of the last step where the step computed it
        self._last_step_buffers = None  # (actions, diagnostics) of the last `advance_step`
        self._bound_step = None  # a one-robot simulator's step kernel bound to its arrays (`advance_step`)
        self._row_block = np.empty((n, len(DIAGNOSTICS)))  # `info`'s scratch rows
        uses_hardware = self.settings.uses_hardware if hardware is None else bool(hardware)
        self.hardware = HardwareState(n, self.settings, self.params) if uses_hardware else None

    states = fixed_array("states", "(N, 8) float64 physical state of each robot, columns as in `dynamics`.")
    time = fixed_array("time", "(N,) s since each robot's episode started.")
    motor_torque = fixed_array("motor_torque", "(N,) N·m, each robot's motor torque in the last step.")
    circulations = fixed_array("circulations", "(N,) int64 passes of each core over the top since its episode began.")
    prev_theta = fixed_array("prev_theta", "(N,) θ before the last step (rad).")
    passes = fixed_array("passes", "(N,) int64 passes over the top in the last step; negative where it was refused.")
    normal_force = fixed_array("normal_force", "(N,) N at the end of the last step where the step computed it.")
    param_matrix = fixed_array("param_matrix", "(N, K) float64 kernel parameters of each robot.")
    radius = fixed_array("radius", "(N,) rolling radius R of each robot (m): a view of `param_matrix`.")

    @property
    def terrain_rows(self) -> np.ndarray:
        """(N, width) the kernel rows of each robot's terrain (read-only: one shared row while all robots share it)."""
        return self.terrains.matrix

    @property
    def row_terrains(self) -> list:
        """The `Terrain` of each robot."""
        return self.terrains.terrains

    @property
    def lost_contact(self) -> np.ndarray:
        """(N,) bool: the robots whose last step was undone because the normal force turned negative."""
        return self.passes == LOST_CONTACT

    def set_row_params(self, row: int, params: FluidRollParams, settings: EnvSettings | None = None) -> None:
        """Give robot ``row`` its own parameters (from its next step on), and its own hardware ``settings``;
        ``ValueError`` if its terrain does not fit."""
        self.row_terrains[row].check_radius(params.body_radius)
        self.row_params[row] = params
        self.param_matrix[row] = kernel_parameters(params)
        if self.hardware is not None:
            self.hardware.set_row(row, settings or self.hardware.row_settings[row], params)
        elif settings is not None and settings != self.settings:
            raise ValueError("this simulator has no hardware state to give a robot its own hardware settings")

    def set_row_terrain(self, row: int, terrain: Terrain) -> None:
        """Give robot ``row`` its own terrain (from its next step on); ``ValueError`` if the carrier does not fit it."""
        terrain.check_radius(self.row_params[row].body_radius)
        self.terrains.set(row, terrain)

    def start_row(self, row: int, state: np.ndarray) -> None:
        """Start a new episode of robot ``row`` from the physical ``state`` (8,): clock, torque and counter at 0.

        With hardware, the delay line, the motor's lag and the energies start at zero too; the
        sensors start with `start_sensors`.
        """
        self.states[row] = state
        self.normal_force[row] = np.nan
        self.time[row] = 0.0
        self.motor_torque[row] = 0.0
        self.circulations[row] = 0
        if self.hardware is not None:
            self.hardware.start_row(row, float(state[THETA_DOT]))

    def start_rows(self, rows: np.ndarray, states: np.ndarray) -> None:
        """`start_row` for robots ``rows`` (int array) from ``states`` (len(rows), 8) at once; no hardware."""
        if self.hardware is not None:
            raise ValueError("start_rows is for simulators without hardware: use start_row")
        self.states[rows] = states
        self.normal_force[rows] = np.nan
        self.time[rows] = 0.0
        self.motor_torque[rows] = 0.0
        self.circulations[rows] = 0

    def start_sensors(self, rows, seeds, biases) -> None:
        """Seed the sensor noise of robots ``rows`` (uint64 ``seeds``), set their gyro ``biases`` (rad/s) and
        take their first readings (after `start_row`)."""
        self.hardware.start_sensors(rows, self.states, self.param_matrix, self.terrain_rows, seeds, biases,
                                    self.settings.dt)

    def step(self, actions: np.ndarray, diagnostics: np.ndarray | None = None) -> np.ndarray:
        """Advance every robot by one control step of ``settings.dt`` at torques ``actions`` · ``max_torque``
        (`advance_step`), and return the (N,) bool mask of the robots whose step was refused."""
        self.advance_step(actions, diagnostics)
        return self.passes < self._no_passes

    def advance_step(self, actions: np.ndarray, diagnostics: np.ndarray | None = None) -> None:
        """Advance every robot by one control step of ``settings.dt`` at torques ``actions`` · ``max_torque``.

        ``actions``: (N,) float64 in [-1, 1] (validated and clipped by the caller).
        ``diagnostics``: an (N, len(`DIAGNOSTICS`)) float64 C-contiguous array that receives every
        robot's diagnostics after its step, in the same compiled call (what `infos` reports; the
        motor's energies are in ``hardware.energy``); None: none are computed. ``passes`` then
        holds each robot's passes over the top in the step, or a negative code where the step was
        refused: its integration failed (``FAILED``: non-finite or exploding state, see
        `integrate.advance_one`) or, on a terrain with the contact check, the carrier would have
        left the ground (``LOST_CONTACT``). A refused step is undone: the robot's state and clock
        stay as they were.
        """
        if self.settings is not self._scalars_of:  # settings are replaced, never changed: compare identities
            s, i = self.settings, self.settings.integrator
            if self.hardware is None:
                head, tail = (s.max_torque, s.dt), (i.code, i.h_max, i.rtol, i.atol)
            else:
                flags = (DC_MOTOR if s.motor == "dc" else 0) | (SENSORS if s.observation == "sensors" else 0)
                head, tail = (s.max_torque, s.dt, flags), (i.code, i.h_max, i.rtol, i.atol)
            self._step_scalars = {report: head + (report,) + tail for report in (False, True)}
            self._scalars_of = s
        bound = self._bound_step
        if (bound is not None and bound[0] is actions and bound[1] is diagnostics and bound[2] is self.settings
                and bound[3] is self.terrains.matrix):
            bound[4](*bound[5])  # the same arrays as the call that bound it: skip the dispatch
            return
        report = diagnostics is not None
        if report and diagnostics is not self._checked_block:  # an array's shape and layout stay: check it once
            if diagnostics.shape != (self.num_robots, len(DIAGNOSTICS)) or not diagnostics.flags.c_contiguous:
                raise ValueError(f"diagnostics must be a C-contiguous ({self.num_robots}, {len(DIAGNOSTICS)}) "
                                 f"array, got {diagnostics.shape}")
            self._checked_block = diagnostics
        scalars = self._step_scalars[report]
        rows = (self.states, actions, self.param_matrix, self.terrains.matrix, self.passes, self.prev_theta,
                self.time, self.circulations, self.motor_torque, self.normal_force)
        if self.hardware is None:
            kernel = _step_rows
        else:
            h = self.hardware
            kernel, rows = step_rows_hardware, rows + (h.matrix, h.state, h.rng)
        if report:
            run_rows(kernel, rows + (diagnostics,), scalars)
        else:  # the unused block is one row: it must not be split with the batch
            run_rows(kernel, rows, scalars, tail=(NO_DIAGNOSTICS,))
        # A single env steps its one robot with the same two buffers every time: from the second such step on,
        # call the compiled kernel directly. Every other array it reads is this simulator's own, never rebound
        # (`fixed_array`); the terrain's matrix and the settings are checked by identity at each step.
        last = self._last_step_buffers
        if self.num_robots == 1 and last is not None and last[0] is actions and last[1] is diagnostics:
            args = rows + ((diagnostics if report else NO_DIAGNOSTICS),) + scalars
            entry = compiled_entry(kernel, args)
            self._bound_step = None if entry is None else (actions, diagnostics, self.settings,
                                                           self.terrains.matrix, entry, args)
        self._last_step_buffers = (actions, diagnostics)

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_bound_step"] = state["_last_step_buffers"] = None  # a compiled entry point does not pickle
        return state

    # -- state ---------------------------------------------------------------------------------
    def snapshot(self, rows=None) -> Snapshot:
        """A copy of the state of robots ``rows`` (default: all)."""
        index = np.arange(self.num_robots) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
        hardware = None if self.hardware is None else self.hardware.snapshot(index)
        return Snapshot(
            self.states[index].copy(), self.time[index].copy(), self.motor_torque[index].copy(),
            self.circulations[index].copy(), self.task_state[index].copy(), self.param_matrix[index].copy(),
            self.terrains.rows(index), self.normal_force[index].copy(), tuple(self.row_params[i] for i in index),
            tuple(self.row_terrains[i] for i in index), hardware,
        )

    def restore(self, snapshot: Snapshot) -> None:
        """Write ``snapshot`` into every robot: one row per robot, or a single row into all of them."""
        n = self.num_robots
        if len(snapshot) not in (1, n):
            raise ValueError(f"cannot restore {len(snapshot)} robot states into a simulator of {n}")
        if snapshot.task_state.shape[1] != self.task_state.shape[1]:
            raise ValueError(f"the snapshot has {snapshot.task_state.shape[1]} task variables, this simulator "
                             f"{self.task_state.shape[1]}")
        if (snapshot.hardware is None) != (self.hardware is None):
            have = "has" if self.hardware is not None else "has no"
            raise ValueError(f"this simulator {have} hardware state (latency, DC motor, sensors) and the snapshot "
                             f"{'has' if snapshot.hardware is not None else 'has no'}")
        for name in Snapshot._ARRAYS:
            if name != "terrain_rows":
                getattr(self, name)[:] = getattr(snapshot, name)
        self.terrains.assign(snapshot.row_terrains, snapshot.terrain_rows)
        self.row_params[:] = list(snapshot.row_params) * n if len(snapshot) == 1 else list(snapshot.row_params)
        if self.hardware is not None:
            self.hardware.restore(snapshot.hardware, n)

    def clone(self, num_robots: int | None = None) -> FluidRollSimulator:
        """A new simulator of ``num_robots`` (default: as many) with these parameters and settings.

        With as many robots, it starts as a copy of this one's state; otherwise at rest (fill it
        with `restore`).
        """
        n = self.num_robots if num_robots is None else num_robots
        other = FluidRollSimulator(n, self.params, self.settings, self.task_state.shape[1], self.hardware is not None)
        if n == self.num_robots:
            other.restore(self.snapshot())
        return other

    # -- diagnostics -----------------------------------------------------------------------------
    def diagnostics(self, rows=None, out: np.ndarray | None = None) -> np.ndarray:
        """(N, len(`DIAGNOSTICS`)) block of every robot's diagnostics now, or only rows ``rows`` written into
        ``out`` (for robots just reset, between a step's diagnostics and its info)."""
        out = np.empty((self.num_robots, len(DIAGNOSTICS))) if out is None else out
        rows = np.arange(self.num_robots) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
        _diagnostics_rows(rows, self.states, self.param_matrix, self.terrain_rows, self.time, self.motor_torque,
                          self.normal_force, out)
        return out

    def ground(self) -> np.ndarray:
        """(N, 3): each robot's height h(X) (m), slope angle α (rad) and normal force N (N) under its last torque."""
        return self.diagnostics()[:, 9:12].copy()

    def info(self, row: int, block: np.ndarray | None = None) -> dict:
        """The physical diagnostics of robot ``row`` as Python scalars (see `infos`), from its row of
        ``block`` (a diagnostics block of the last step) or computed now."""
        if block is None:
            block = self.diagnostics([row], self._row_block)
        values = block[row].tolist()
        info = dict(zip(DIAGNOSTICS, values))
        info["circulations"] = int(self.circulations[row])
        info["upper_hemisphere"] = values[D_UPPER] > 0.5
        if self.hardware is not None and self.settings.motor == "dc":  # the motor's energy in the last step
            energy = self.hardware.energy[row].tolist()
            info["motor_electrical_energy"], info["motor_mechanical_work"] = energy
        return info

    def infos(self, block: np.ndarray | None = None) -> dict:
        """The physical diagnostics of all robots, each an (N,) array: columns (views) of ``block``, a
        diagnostics block of the last step that nobody writes again, or of one computed now.

        ``theta``, ``theta_dot``, ``gamma``, ``gamma_dot`` (rad, rad/s), ``rod_position`` (m),
        ``rod_velocity`` (m/s), ``stroke``, ``x`` = R θ (m, the distance rolled along the path),
        ``horizontal_position`` X (m), ``height`` h(X) of the carrier's centre (m),
        ``slope_angle`` α (rad), ``normal_force`` N (N, docs/model.md §11), ``time`` (s),
        ``motor_torque`` (N·m), ``circulations`` (passes over the top since the start) and
        ``upper_hemisphere`` (cos φ < 0); with ``motor="dc"`` also ``motor_electrical_energy`` and
        ``motor_mechanical_work``, the energy the motor drew and the work it did on the screw in
        the last step (J).
        """
        block = self.diagnostics() if block is None else block
        infos = {name: block[:, k] for k, name in enumerate(DIAGNOSTICS[:D_UPPER])}
        infos["circulations"] = self.circulations.copy()
        infos["upper_hemisphere"] = block[:, D_UPPER] > 0.5
        if self.hardware is not None and self.settings.motor == "dc":
            infos["motor_electrical_energy"] = self.hardware.energy[:, 0].copy()
            infos["motor_mechanical_work"] = self.hardware.energy[:, 1].copy()
        return infos
