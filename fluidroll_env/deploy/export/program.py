"""A policy as a straight-line program: the one description that the ONNX, TorchScript and C exports are made from.

A `Program` maps an observation (``obs_size`` floats, exactly what the env gives) and a state
(``state_size`` floats, zero at an episode's start) to one action in [-1, 1] and the next
state. Its `ops` run in order on one vector ``x`` (the observation at first, the action at the
end); the ops that remember (`Stack`, `LSTM`, `PDLaw` on raw sensors) own a slice of the state.
`from_sb3` reads a Stable-Baselines3 agent (its normalisation, frame stack, LSTM, actor network,
the deterministic action and the action's scaling and clipping; for a residual policy the
classical law first, its command appended to the observation, and `Residual` composing the two
at the end); `from_pd` writes the classical PD law. Batch-renormalisation layers (CrossQ) and
other per-feature affine maps are folded into the neighbouring linear layer. Every weight is
float32.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Program", "Normalize", "Stack", "Dense", "Activation", "LSTM", "Clip", "Affine", "PDLaw", "Residual",
    "ExportError",
    "ACTIVATIONS", "fold_affines",
]

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "sigmoid", "silu")
"""The element-wise activations an export can hold (those of torch.nn that SB3 networks use)."""


class ExportError(ValueError):
    """A policy that cannot be exported, with the reason (a ``ValueError``, so the command lines print it)."""


def _f32(a) -> np.ndarray:
    out = np.ascontiguousarray(np.asarray(a, dtype=np.float32))
    if not np.all(np.isfinite(out)):
        raise ExportError("the policy holds a non-finite weight (NaN or inf); it cannot be exported")
    return out


@dataclass
class Normalize:
    """VecNormalize's observation normalisation: x ← clip((x − mean) / std, −clip, clip), std = √(var + ε)."""

    mean: np.ndarray
    std: np.ndarray
    clip: float


@dataclass
class Stack:
    """VecFrameStack: the last ``k`` observations of ``n`` entries side by side, oldest first (state slice k·n)."""

    n: int
    k: int
    offset: int = 0


@dataclass
class Dense:
    """x ← W x + b, W of shape (out, in)."""

    weight: np.ndarray
    bias: np.ndarray


@dataclass
class Activation:
    """An element-wise activation of `ACTIVATIONS`; ``alpha`` is ELU's α or LeakyReLU's slope."""

    kind: str
    alpha: float = 0.0


@dataclass
class LSTM:
    """One LSTM layer as torch.nn.LSTM computes it (gates i, f, g, o); state slice [h, c], 2 · hidden floats."""

    w_ih: np.ndarray
    w_hh: np.ndarray
    bias: np.ndarray  # b_ih + b_hh
    offset: int = 0

    @property
    def hidden(self) -> int:
        return self.w_hh.shape[1]


@dataclass
class Clip:
    """x ← min(max(x, low), high), element-wise."""

    low: np.ndarray
    high: np.ndarray


@dataclass
class Affine:
    """x ← x · scale + shift, element-wise (action rescaling; batch norm before folding)."""

    scale: np.ndarray
    shift: np.ndarray


@dataclass
class PDLaw:
    """The ``pd`` law (`fluidroll_env.control.PDController`) on the state observation or the raw sensors.

    ``source`` "state": φ = atan2(obs₀, obs₁), φ̇ = 10 rad/s · (obs₂ + obs₃) (the observation's scales).
    ``source`` "raw": φ = tilt + Hall
    angle from their sines and cosines, φ̇ = gyro + the Hall angle's change over the last step (0 at the
    first step; state slice [has last, last Hall angle]). T = kp (φ − target) + kd φ̇ (N·m); the action
    is clip(T / max_torque, −1, 1), or with a DC motor (``motor`` = (stall torque N·m, no-load speed
    rad/s)) the voltage |T|/T_stall + ω/ω₀ capped at 1 with T's sign, ω the screw's speed from the rod rate.

    With ``append`` (the classical controller of a residual policy) the observation is kept and the
    command u put after it, x ← [x, u], as the residual policy observes it; the `Residual` op at the
    end of the program reads that step's u back.
    """

    source: str
    kp: float
    kd: float
    target: float
    max_torque: float
    dt: float
    motor: tuple[float, float] | None = None
    screw_lead: float = 0.0
    offset: int = 0
    append: bool = False

    @property
    def state_size(self) -> int:
        return 2 if self.source == "raw" else 0


@dataclass
class Residual:
    """A residual policy's command: x ← clip(u + scale · clip(x, −1, 1), −1, 1), u the command of this step's
    `PDLaw` (``append``), as `fluidroll_env.control.residual.combine` computes it."""

    scale: float


@dataclass
class Program:
    """An exportable policy: ``ops`` from an observation of ``obs_size`` floats to one action, with a state."""

    obs_size: int
    ops: list = field(default_factory=list)
    description: str = ""

    @property
    def state_size(self) -> int:
        """Floats of state (frame stack, LSTM h and c, the PD law's last Hall angle); zero at an episode's start."""
        size = 0
        for op in self.ops:
            if isinstance(op, Stack):
                size = max(size, op.offset + op.n * op.k)
            elif isinstance(op, LSTM):
                size = max(size, op.offset + 2 * op.hidden)
            elif isinstance(op, PDLaw):
                size = max(size, op.offset + op.state_size)
        return size

    def widths(self) -> list[int]:
        """The length of x after each op (the first entry is the observation's)."""
        width = [self.obs_size]
        base = False
        for i, op in enumerate(self.ops):
            w = width[-1]
            if isinstance(op, PDLaw) and i != 0:
                raise ExportError("the pd law reads the env's observation: it must be the program's first op")
            if isinstance(op, Stack):
                if w != op.n:
                    raise ExportError(f"frame stack of {op.n}-entry observations given {w} entries")
                w = op.n * op.k
            elif isinstance(op, Dense):
                if op.weight.shape[1] != w:
                    raise ExportError(f"linear layer of {op.weight.shape[1]} inputs given {w}")
                w = op.weight.shape[0]
            elif isinstance(op, LSTM):
                if op.w_ih.shape[1] != w:
                    raise ExportError(f"LSTM of {op.w_ih.shape[1]} inputs given {w}")
                w = op.hidden
            elif isinstance(op, PDLaw):
                w, base = (w + 1, True) if op.append else (1, base)
            elif isinstance(op, Residual):
                if not base:
                    raise ExportError("a residual correction without the classical command it corrects")
                if w != 1:
                    raise ExportError(f"a residual correction of {w} values; FluidRoll takes one action")
            width.append(w)
        if width[-1] != 1:
            raise ExportError(f"the policy ends with {width[-1]} values; FluidRoll takes one action")
        return width

    def scratch_width(self) -> int:
        """Floats in each of the two scratch vectors of a step (an LSTM keeps its new h and c there)."""
        return max([*self.widths(), *(2 * op.hidden for op in self.ops if isinstance(op, LSTM))])

    def digest(self) -> str:
        """SHA-256 of the program's ops and weights: two exports of one policy carry the same digest."""
        h = hashlib.sha256()
        for op in self.ops:
            h.update(type(op).__name__.encode())
            for value in vars(op).values():
                h.update(np.asarray(value, dtype=np.float64).tobytes() if not isinstance(value, str)
                         else value.encode())
        return h.hexdigest()

    def footprint(self) -> dict:
        """Flash (bytes of weights), RAM (bytes of state and of the two scratch vectors), multiply-accumulates
        and transcendental calls (tanh, exp, atan2) per step."""
        weights = macs = transcendental = 0
        for op, w_out in zip(self.ops, self.widths()[1:]):
            if isinstance(op, Dense):
                weights += op.weight.size + op.bias.size
                macs += op.weight.size
            elif isinstance(op, LSTM):
                weights += op.w_ih.size + op.w_hh.size + op.bias.size
                macs += op.w_ih.size + op.w_hh.size + 3 * op.hidden
                transcendental += 5 * op.hidden
            elif isinstance(op, Normalize):
                weights += op.mean.size + op.std.size
                macs += op.mean.size
            elif isinstance(op, (Clip, Affine)):
                weights += 2 * w_out
                macs += w_out if isinstance(op, Affine) else 0
            elif isinstance(op, Activation):
                transcendental += w_out if op.kind in ("tanh", "elu", "sigmoid", "silu") else 0
            elif isinstance(op, PDLaw):
                weights += 10
                macs += 6
                transcendental += 2 if op.source == "raw" else 1
            elif isinstance(op, Residual):
                weights += 1
                macs += 1
        return {"weights_bytes": 4 * weights, "state_bytes": 4 * self.state_size,
                "scratch_bytes": 4 * 2 * self.scratch_width(), "macs": int(macs),
                "transcendental": int(transcendental)}


def fold_affines(ops: list) -> list:
    """``ops`` with every `Affine` that touches a `Dense` folded into it (batch norm in eval mode is one)."""
    out: list = []
    for op in ops:
        if isinstance(op, Affine) and out and isinstance(out[-1], Dense):  # after a layer: scale its rows
            last = out[-1]
            out[-1] = Dense(_f32(last.weight.astype(np.float64) * op.scale[:, None]),
                            _f32(last.bias.astype(np.float64) * op.scale + op.shift))
        elif isinstance(op, Dense) and out and isinstance(out[-1], Affine):  # before a layer: scale its columns
            prev = out.pop()
            w = op.weight.astype(np.float64)
            out.append(Dense(_f32(w * prev.scale[None, :]), _f32(op.bias + w @ prev.shift)))
        else:
            out.append(op)
    return out


# --- reading torch modules -------------------------------------------------------------------------------------

def _module_ops(module) -> list:
    """The ops of a torch module made of Linear, activations, Hardtanh, Flatten/Identity and batch (re)norm."""
    import torch.nn as nn

    name = type(module).__name__
    if isinstance(module, nn.Sequential):
        return [op for child in module for op in _module_ops(child)]
    if isinstance(module, nn.Linear):
        bias = module.bias.detach().cpu().numpy() if module.bias is not None else np.zeros(module.out_features)
        return [Dense(_f32(module.weight.detach().cpu().numpy()), _f32(bias))]
    if isinstance(module, (nn.Identity, nn.Flatten)):
        return []
    simple = {nn.Tanh: "tanh", nn.ReLU: "relu", nn.Sigmoid: "sigmoid", nn.SiLU: "silu"}
    for cls, kind in simple.items():
        if isinstance(module, cls):
            return [Activation(kind)]
    if isinstance(module, nn.ELU):
        return [Activation("elu", float(module.alpha))]
    if isinstance(module, nn.LeakyReLU):
        return [Activation("leaky_relu", float(module.negative_slope))]
    if isinstance(module, nn.Hardtanh):
        return [Clip(np.array([module.min_val], np.float32), np.array([module.max_val], np.float32))]
    if isinstance(module, nn.BatchNorm1d) or name.startswith("BatchRenorm"):
        if module.training:
            raise ExportError(f"{name} is in training mode; export the policy in eval mode")
        if isinstance(module, nn.BatchNorm1d):
            mean, var, eps = module.running_mean, module.running_var, module.eps
            gamma, beta = module.weight, module.bias
        else:  # sb3_contrib's BatchRenorm: running statistics ra_mean, ra_var in eval mode
            mean, var, eps = module.ra_mean, module.ra_var, module.eps
            gamma, beta = (module.scale, module.bias) if module.affine else (None, None)
        mean = mean.detach().cpu().numpy().astype(np.float64)
        inv = 1.0 / np.sqrt(var.detach().cpu().numpy().astype(np.float64) + eps)
        g = np.ones_like(mean) if gamma is None else gamma.detach().cpu().numpy().astype(np.float64)
        b = np.zeros_like(mean) if beta is None else beta.detach().cpu().numpy().astype(np.float64)
        return [Affine(g * inv, b - g * inv * mean)]
    raise ExportError(f"a {name} layer cannot be exported; exportable layers: Linear, Tanh, ReLU, ELU, LeakyReLU, "
                      "Sigmoid, SiLU, Hardtanh, BatchNorm1d, BatchRenorm")


def _check_flat(extractor, what: str) -> None:
    from ...envs.privileged import ACTOR

    if type(extractor).__name__ == "PartsExtractor" and tuple(extractor.keys) == (ACTOR,):
        return  # a privileged critic's policy: the actor reads the env's observation alone, flattened
    if type(extractor).__name__ != "FlattenExtractor":
        raise ExportError(f"{what} uses a {type(extractor).__name__} features extractor; only the flat "
                          "MlpPolicy observation (FlattenExtractor, or the actor's part of a privileged "
                          "observation) is exported")


def _lstm_ops(lstm) -> list:
    """One `LSTM` op per layer of a torch.nn.LSTM (unidirectional, batch_first or not, with biases)."""
    if lstm.bidirectional or lstm.proj_size:
        raise ExportError("a bidirectional or projected LSTM cannot be exported")
    ops = []
    for layer in range(lstm.num_layers):
        def get(n, layer=layer):
            return getattr(lstm, f"{n}_l{layer}").detach().cpu().numpy().astype(np.float64)

        bias = get("bias_ih") + get("bias_hh") if lstm.bias else np.zeros(4 * lstm.hidden_size)
        ops.append(LSTM(_f32(get("weight_ih")), _f32(get("weight_hh")), _f32(bias)))
    return ops


def _action_bounds(space) -> tuple[np.ndarray, np.ndarray]:
    low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    if low.shape != (1,) or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ExportError(f"the agent's action space {space} is not one bounded value")
    return low, high


def _unscale(space) -> list:
    """SB3's ``unscale_action`` for a squashed policy: [-1, 1] → [low, high]."""
    low, high = _action_bounds(space)
    if np.allclose(low, -1.0) and np.allclose(high, 1.0):
        return []
    return [Affine(_f32(0.5 * (high - low)), _f32(low + 0.5 * (high - low)))]


def from_sb3(agent, obs_size: int) -> Program:
    """The program of an `SB3Agent` (reset on its env, so that ``n_stack`` is known), as its ``act`` computes it.

    ``obs_size`` is the env's observation length. Raises `ExportError` for an algorithm or a policy
    that cannot be exported (a non-flat features extractor, a layer without an export, a discrete
    action), naming it.
    """
    policy = agent.model.policy
    policy.set_training_mode(False)  # as predict does: batch norm on its running statistics
    algo = agent.algo
    ops: list = []
    width = obs_size  # what the policy observes at each step: the env's observation, and a residual's command
    if agent.residual is not None:  # the classical command first, on the raw observation, appended to it
        ops.append(_residual_base(agent))
        width += 1
    if agent.normalization is not None and getattr(agent.normalization, "norm_obs", True):
        rms = agent.normalization.obs_rms
        std = np.sqrt(np.asarray(rms.var, np.float64) + float(agent.normalization.epsilon))
        if np.shape(rms.mean) != (width,):
            raise ExportError(f"normalisation statistics of shape {np.shape(rms.mean)} for a {width}-entry "
                              "observation")
        ops.append(Normalize(_f32(rms.mean), _f32(std), float(agent.normalization.clip_obs)))
    if agent.n_stack > 1:
        ops.append(Stack(width, agent.n_stack))
    space = agent.model.action_space
    if type(space).__name__ != "Box":
        raise ExportError(f"{algo} agent with a {type(space).__name__} action space; FluidRoll exports take one "
                          "continuous action")
    if algo in ("ppo", "a2c", "trpo", "ppo_lstm"):
        _check_flat(policy.pi_features_extractor if hasattr(policy, "pi_features_extractor")
                    else policy.features_extractor, algo)
        if algo == "ppo_lstm":
            ops += _lstm_ops(policy.lstm_actor)
        ops += _module_ops(policy.mlp_extractor.policy_net)
        ops += _module_ops(policy.action_net)
        if getattr(policy, "squash_output", False):  # gSDE with a squashed output
            ops += [Activation("tanh")] + _unscale(space)
        else:
            low, high = _action_bounds(space)
            ops.append(Clip(_f32(low), _f32(high)))
    elif algo in ("sac", "tqc", "crossq", "td3", "ddpg"):
        actor = policy.actor
        _check_flat(actor.features_extractor, algo)
        if algo in ("td3", "ddpg"):
            ops += _module_ops(actor.mu)  # ends with its own tanh
        else:
            ops += _module_ops(actor.latent_pi) + _module_ops(actor.mu) + [Activation("tanh")]
        ops += _unscale(space)
    else:
        raise ExportError(f"{algo} agents cannot be exported; exportable: ppo, a2c, trpo, ppo_lstm (RecurrentPPO), "
                          "sac, td3, ddpg, tqc, crossq")
    ops = fold_affines(ops)
    if any(isinstance(op, Affine) for op in ops[:-1]):
        raise ExportError(f"{algo} agent: a batch-norm layer between two activations cannot be folded")
    description = f"{algo} agent {agent.name}"
    if agent.residual is not None:
        ops.append(Residual(float(agent.residual.scale)))
        description = (f"{algo} residual policy {agent.name}: clip({agent.residual.spec} + "
                       f"{agent.residual.scale:g} × correction, ±1)")
    program = Program(obs_size, _assign_state(ops), description=description)
    program.widths()
    return program


def _residual_base(agent) -> PDLaw:
    """The classical law of a residual `SB3Agent`, reset on its env: its command appended to the observation.

    Raises `ExportError` where that controller cannot be exported (it runs the particle filter, or
    follows a task's outer loop), naming the residual policy and its controller.
    """
    driver = agent.residual
    who = f"{agent.name} is a residual policy (a learned correction to {driver.spec!r})"
    law = _pd_law(driver.controller,
                  refused=f"{who}, and {driver.spec!r} on this env",
                  instead="export a residual policy on pd-raw, which reads the sensors directly, or a policy "
                          "trained without the residual option")
    if driver.feature_size() != 1:
        raise ExportError(f"{who} that observes {driver.feature_size()} entries of its controller; only its "
                          "command is exported")
    law.append = True
    return law


def _pd_law(controller, refused: str, instead: str) -> PDLaw:
    """The `PDLaw` of a `PDController` reset on its env; `ExportError` (``refused`` … ``instead``) where it
    needs the particle filter or a task's outer loop."""
    from ...envs.tasks.base import Task

    if controller.source == "estimator":
        raise ExportError(
            f"{refused} reads the state from a particle filter ({controller.filter.particles} particles, each a "
            "copy of the simulator stepped at every control step); that does not fit a microcontroller and is not "
            f"exported (docs/export.md, footprint table): {instead}")
    task = controller.task
    if type(task).lean_target is not Task.lean_target:
        raise ExportError(f"{refused} follows the outer loop of the {task.name} task (the lean angle from the "
                          "task's observation), which is not exported; only tasks that hold a constant angle are")
    dt = float(controller.dt)
    motor = None
    if controller.motor is not None:
        motor = (float(controller.motor[0]), float(controller.motor[1]))
    law = PDLaw(source=controller.source, kp=float(controller.kp), kd=float(controller.kd),
                target=float(controller.gains["target"]), max_torque=float(controller.max_torque), dt=dt,
                motor=motor, screw_lead=float(controller.screw_lead))
    for name, value in (("dt", dt), ("max_torque", law.max_torque), ("kp", law.kp), ("kd", law.kd)):
        if not (math.isfinite(value) and (value > 0 or name in ("kp", "kd"))):
            raise ExportError(f"pd {name} = {value!r} cannot be exported ({refused})")
    return law


def from_pd(controller, env) -> Program:
    """The program of a `PDController` reset on ``env``: ``pd`` on the state observation or ``pd-raw``.

    Raises `ExportError` for ``pd`` on an env that observes its sensors (it runs a particle filter,
    200 copies of the simulator, at every step) and for a task whose outer loop is not a constant
    angle (speed, goal).
    """
    law = _pd_law(controller, refused=f"{controller.name} on this env",
                  instead="export pd-raw, which reads the sensors directly, or a trained agent")
    obs_size = int(env.observation_space.shape[0])
    return Program(obs_size, [law], description=f"{controller.name} ({controller.source})")


def _assign_state(ops: list) -> list:
    """Give every op that remembers its own slice of the state, in order."""
    offset = 0
    for op in ops:
        if isinstance(op, Stack):
            op.offset, offset = offset, offset + op.n * op.k
        elif isinstance(op, LSTM):
            op.offset, offset = offset, offset + 2 * op.hidden
        elif isinstance(op, PDLaw):
            op.offset, offset = offset, offset + op.state_size
    return ops
