"""A `Program` as a torch module, and its ONNX and TorchScript files.

`PolicyModule` computes ``(action, next_state) = module(obs, state)`` for a batch: ``obs`` of shape
(B, obs_size), ``state`` of shape (B, max(state_size, 1)) (one unused float for a policy without
state, so that every export has the same two inputs and outputs), zero at an episode's start.
`write_onnx` exports it with ``torch.onnx`` (inputs ``obs``, ``state``; outputs ``action``,
``state_out``; the batch dimension free) and checks the file with ``onnx.checker``;
`write_torchscript` scripts it with ``torch.jit.trace``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ...physics.observation import GAMMA_DOT_SCALE, ROD_VELOCITY_SCALE, THETA_DOT_SCALE
from .program import LSTM, Activation, Affine, Clip, Dense, ExportError, Normalize, PDLaw, Program, Residual, Stack

__all__ = ["PolicyModule", "write_onnx", "write_torchscript", "ONNX_OPSET"]

ONNX_OPSET = 17
"""The ONNX operator set of the exports (onnxruntime ≥ 1.13 runs it)."""


def _module(program: Program):
    import torch

    def const(a):
        return torch.as_tensor(np.asarray(a, dtype=np.float32))

    class PolicyModule(torch.nn.Module):
        """``(action (B, 1), next state (B, S)) = module(obs (B, obs_size), state (B, S))``, S ≥ 1."""

        def __init__(self):
            super().__init__()
            self.program = program
            self.ops = program.ops
            self.state_width = max(program.state_size, 1)
            self.consts = torch.nn.ParameterList()  # kept in the module so that trace and ONNX hold them
            self.refs = []
            for op in program.ops:
                arrays = {k: v for k, v in vars(op).items() if isinstance(v, np.ndarray)}
                ref = {}
                for key, value in arrays.items():
                    ref[key] = len(self.consts)
                    self.consts.append(torch.nn.Parameter(const(value), requires_grad=False))
                self.refs.append(ref)

        def forward(self, obs, state):
            x = obs
            base = None  # a residual policy's classical command of this step
            parts = []  # (offset, tensor) of the next state
            for op, ref in zip(self.ops, self.refs):
                c = {k: self.consts[i] for k, i in ref.items()}
                if isinstance(op, Normalize):
                    x = torch.clamp((x - c["mean"]) / c["std"], -op.clip, op.clip)
                elif isinstance(op, Stack):
                    old = state[:, op.offset + op.n: op.offset + op.n * op.k]
                    x = torch.cat([old, x], dim=1)
                    parts.append((op.offset, x))
                elif isinstance(op, Dense):
                    x = x @ c["weight"].t() + c["bias"]
                elif isinstance(op, Activation):
                    x = _activation(torch, op, x)
                elif isinstance(op, LSTM):
                    hidden = op.hidden
                    h = state[:, op.offset: op.offset + hidden]
                    cell = state[:, op.offset + hidden: op.offset + 2 * hidden]
                    gates = x @ c["w_ih"].t() + h @ c["w_hh"].t() + c["bias"]
                    i = torch.sigmoid(gates[:, :hidden])
                    f = torch.sigmoid(gates[:, hidden: 2 * hidden])
                    g = torch.tanh(gates[:, 2 * hidden: 3 * hidden])
                    o = torch.sigmoid(gates[:, 3 * hidden:])
                    cell = f * cell + i * g
                    x = o * torch.tanh(cell)
                    parts.append((op.offset, torch.cat([x, cell], dim=1)))
                elif isinstance(op, Clip):
                    x = torch.minimum(torch.maximum(x, c["low"]), c["high"])
                elif isinstance(op, Affine):
                    x = x * c["scale"] + c["shift"]
                elif isinstance(op, PDLaw):
                    command, part = _pd(torch, op, x, state)
                    if op.append:  # the observation, then the command: what a residual policy observes
                        base, x = command, torch.cat([x, command], dim=1)
                    else:
                        x = command
                    if part is not None:
                        parts.append((op.offset, part))
                elif isinstance(op, Residual):
                    x = torch.clamp(base + op.scale * torch.clamp(x, -1.0, 1.0), -1.0, 1.0)
            pieces, at = [], 0
            for offset, part in sorted(parts, key=lambda p: p[0]):
                assert offset == at
                pieces.append(part)
                at += part.shape[1]
            if at < self.state_width:
                pieces.append(state[:, at:self.state_width])
            return x, torch.cat(pieces, dim=1)

    return PolicyModule()


def _activation(torch, op: Activation, x):
    if op.kind == "tanh":
        return torch.tanh(x)
    if op.kind == "relu":
        return torch.relu(x)
    if op.kind == "sigmoid":
        return torch.sigmoid(x)
    if op.kind == "silu":
        return x * torch.sigmoid(x)
    if op.kind == "elu":
        return torch.where(x > 0, x, op.alpha * (torch.exp(x) - 1.0))
    if op.kind == "leaky_relu":
        return torch.where(x > 0, x, op.alpha * x)
    raise ExportError(f"activation {op.kind!r} has no export")


def _pd(torch, op: PDLaw, obs, state):
    """The PD law (`PDLaw`) on a batch; returns (action (B, 1), next state slice or None)."""
    part = None
    if op.source == "state":
        phi = torch.atan2(obs[:, 0:1], obs[:, 1:2])
        phi_dot = obs[:, 2:3] * THETA_DOT_SCALE + obs[:, 3:4] * GAMMA_DOT_SCALE
    else:
        tilt = torch.atan2(obs[:, 1:2], obs[:, 2:3])
        hall = torch.atan2(obs[:, 3:4], obs[:, 4:5])
        phi = tilt + hall
        phi = phi - 2.0 * math.pi * torch.floor((phi + math.pi) / (2.0 * math.pi))  # to [−π, π), as atan2 of sin, cos
        has_last = state[:, op.offset: op.offset + 1]
        last = state[:, op.offset + 1: op.offset + 2]
        step = hall - last
        wrapped = step - 2.0 * math.pi * torch.floor((step + math.pi) / (2.0 * math.pi))
        rate = torch.where(has_last > 0.5, wrapped / op.dt, torch.zeros_like(hall))
        phi_dot = obs[:, 0:1] * THETA_DOT_SCALE + rate
        part = torch.cat([torch.ones_like(hall), hall], dim=1)
    torque = op.kp * (phi - op.target) + op.kd * phi_dot
    if op.motor is None:
        action = torch.clamp(torque / op.max_torque, -1.0, 1.0)
    else:
        stall, no_load = op.motor
        rod_rate = obs[:, 6:7] if op.source == "raw" else obs[:, 5:6]
        speed = 2.0 * math.pi * torch.abs(rod_rate * ROD_VELOCITY_SCALE) / op.screw_lead
        voltage = torch.clamp(torch.abs(torque) / stall + speed / no_load, max=1.0)
        action = torch.where(torque < 0, -voltage, voltage)
    return action, part


def PolicyModule(program: Program):  # noqa: N802 - builds the class around the program
    """The torch module of ``program`` (see the module docstring), in eval mode, without gradients."""
    module = _module(program)
    module.eval()
    return module


def _example(program: Program):
    import torch

    return torch.zeros(1, program.obs_size), torch.zeros(1, max(program.state_size, 1))


def write_onnx(program: Program, path: str) -> None:
    """Write ``program`` as an ONNX model at ``path`` (atomically) and check it with ``onnx.checker``."""
    try:
        import onnx
        import torch
    except ImportError as exc:
        raise ExportError(f"the ONNX export needs torch and onnx (pip install -e '.[export]'): {exc}") from None
    from ...util.atomic import atomic_save

    module = PolicyModule(program)
    axes = {name: {0: "batch"} for name in ("obs", "state", "action", "state_out")}

    def save(tmp: str) -> None:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript-based exporter announces its successor
            torch.onnx.export(module, _example(program), tmp, input_names=["obs", "state"],
                              output_names=["action", "state_out"], dynamic_axes=axes, opset_version=ONNX_OPSET,
                              dynamo=False)
        onnx.checker.check_model(onnx.load(tmp), full_check=True)

    atomic_save(save, path, suffix=".onnx")


def write_torchscript(program: Program, path: str) -> None:
    """Write ``program`` as a TorchScript module at ``path`` (atomically); ``torch.jit.load`` reads it."""
    import torch

    from ...util.atomic import atomic_save

    module = PolicyModule(program)
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(module, _example(program), check_trace=False)
    atomic_save(lambda tmp: traced.save(tmp), path, suffix=".pt")
