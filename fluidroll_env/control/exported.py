"""Exported policies as controllers: an ONNX file (``<file>.onnx``) and a C export (``c:<folder>``).

Both are the files ``python -m fluidroll_env.export`` writes (`fluidroll_env.deploy.export`):
a policy ``(obs, state) -> (action, state)`` whose state is zero at every episode's start.
`OnnxPolicy` runs the ONNX model with onnxruntime; `CPolicy` compiles the folder's
``fluidroll_policy.c`` with the system's C compiler (``$CC``, else ``cc``; C99, warnings as errors)
into a shared library and calls ``fluidroll_policy_reset`` and ``fluidroll_policy_step`` through
``ctypes``. `compile_c` is the compiler call both this module and the export's tools use.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import shutil
import subprocess
import tempfile

import numpy as np

from .base import Controller

__all__ = ["OnnxPolicy", "CPolicy", "compile_c", "C_FLAGS", "read_manifest"]

C_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror")
"""The flags every C export is compiled with: C99, optimised, every warning an error."""

_MANIFEST = "manifest.json"


def read_manifest(folder: str) -> dict | None:
    """The ``manifest.json`` of an export folder, or None if there is none; ``ValueError`` if it is unreadable."""
    path = os.path.join(folder, _MANIFEST)
    if not os.path.isfile(path):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path} cannot be read: {exc}") from None


def compile_c(sources, output: str, shared: bool = False, flags=C_FLAGS) -> str:
    """Compile C ``sources`` into ``output`` (an executable, or with ``shared`` a shared library) with ``$CC``/cc.

    Raises ``ValueError`` naming the compiler and its messages when it is missing or the code does
    not compile. Returns ``output``.
    """
    compiler = os.environ.get("CC", "cc")
    if shutil.which(compiler) is None:
        raise ValueError(f"no C compiler: {compiler!r} is not on PATH (set CC to one)")
    command = [compiler, *flags, *(["-shared", "-fPIC"] if shared else []), *map(str, sources), "-o", output, "-lm"]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        raise ValueError(f"{' '.join(command)} took over 120 s") from None
    if done.returncode != 0:
        raise ValueError(f"{' '.join(command)} failed:\n{done.stderr.strip()}")
    return output


class _ExportedPolicy(Controller):
    """A policy with an explicit state: ``step(obs, state) -> (action, state)``, the state zero at `reset`."""

    def __init__(self, name: str, obs_size: int, state_size: int, manifest: dict | None):
        super().__init__()
        self.name = name
        self.obs_size = int(obs_size)
        self.state_size = int(state_size)
        self.manifest = manifest
        self.state = np.zeros(self.state_size, dtype=np.float32)

    def _check(self, env) -> None:
        shape = env.observation_space.shape
        if shape != (self.obs_size,):
            trained = (self.manifest or {}).get("env_id")
            hint = f" (it was exported for {trained})" if trained else ""
            raise ValueError(f"exported policy {self.name!r} reads {self.obs_size} observation entries{hint}; "
                             f"the env gives shape {shape}")

    def prepare(self, env, seeds) -> None:
        self._check(env)

    def reset(self, env) -> None:
        super().reset(env)
        self._check(env)
        self.state[:] = 0.0

    def act(self, obs, info):
        obs = np.ascontiguousarray(obs, dtype=np.float32).reshape(-1)
        if obs.shape != (self.obs_size,):
            raise ValueError(f"exported policy {self.name!r} takes {self.obs_size} observation entries, got "
                             f"{obs.size}")
        action = self.step(obs)
        if not np.isfinite(action):
            raise ValueError(f"exported policy {self.name!r} returned a non-finite action {action!r}")
        return np.array([action], dtype=np.float32)

    def reset_state(self) -> None:
        """Zero the state, as at an episode's start (`reset` does it too)."""
        self.state[:] = 0.0

    def step(self, obs: np.ndarray) -> float:
        """One step on a float32 observation: updates ``self.state``, returns the action."""
        raise NotImplementedError

    def details(self) -> dict:
        source = (self.manifest or {}).get("source", {})
        return {"format": type(self).__name__, "obs_size": self.obs_size, "state_size": self.state_size,
                "trained_env_id": (self.manifest or {}).get("env_id"), "source_sha256": source.get("sha256"),
                "source": source.get("spec")}


class OnnxPolicy(_ExportedPolicy):
    """``<file>.onnx``: an exported policy run by onnxruntime (inputs ``obs``, ``state``; outputs ``action``,
    ``state_out``), the manifest read from the file's folder when there is one."""

    def __init__(self, path: str, name: str | None = None):
        if not os.path.isfile(path):
            raise ValueError(f"ONNX policy {path!r}: no such file")
        try:
            import onnxruntime
        except ImportError:
            raise ValueError("ONNX policies need onnxruntime: pip install -e '.[export]'") from None
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        try:
            self.session = onnxruntime.InferenceSession(path, options, providers=["CPUExecutionProvider"])
        except Exception as exc:
            raise ValueError(f"{path} cannot be loaded as an ONNX model: {str(exc).splitlines()[0]}") from None
        inputs = {i.name: i.shape for i in self.session.get_inputs()}
        if set(inputs) != {"obs", "state"}:
            raise ValueError(f"{path} is not a FluidRoll policy export: its inputs are {sorted(inputs)}, not obs "
                             "and state (python -m fluidroll_env.export writes them)")
        super().__init__(name or path, inputs["obs"][1], inputs["state"][1],
                         read_manifest(os.path.dirname(os.path.abspath(path))))

    def step(self, obs):
        action, state = self.session.run(None, {"obs": obs[None], "state": self.state[None]})
        self.state = state[0]
        return float(action[0, 0])

    def run_batch(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step of a batch: ``obs`` (B, obs_size), ``state`` (B, state_size) → actions (B,), states."""
        action, state = self.session.run(None, {"obs": np.ascontiguousarray(obs, np.float32),
                                                "state": np.ascontiguousarray(state, np.float32)})
        return action[:, 0], state


_DEFINE = re.compile(r"#define\s+FLUIDROLL_POLICY_(OBS|STATE)_SIZE\s+(\d+)")


class CPolicy(_ExportedPolicy):
    """``c:<folder>``: a C export, compiled into a shared library (in a temporary folder) and called via ctypes."""

    def __init__(self, folder: str, name: str | None = None):
        source = os.path.join(folder, "fluidroll_policy.c")
        header = os.path.join(folder, "fluidroll_policy.h")
        if not (os.path.isfile(source) and os.path.isfile(header)):
            raise ValueError(f"C policy {folder!r}: no fluidroll_policy.c and fluidroll_policy.h there "
                             "(python -m fluidroll_env.export AGENT --format c --out FOLDER writes them)")
        with open(header, encoding="utf-8") as f:
            sizes = dict(_DEFINE.findall(f.read()))
        if set(sizes) != {"OBS", "STATE"}:
            raise ValueError(f"{header} does not define FLUIDROLL_POLICY_OBS_SIZE and FLUIDROLL_POLICY_STATE_SIZE")
        self._build = tempfile.mkdtemp(prefix="fluidroll-c-policy-")
        library = compile_c([source], os.path.join(self._build, "libfluidroll_policy.so"), shared=True)
        self.library = ctypes.CDLL(library)
        self.library.fluidroll_policy_step.restype = ctypes.c_float
        self.library.fluidroll_policy_step.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self.library.fluidroll_policy_reset.restype = None
        self.library.fluidroll_policy_reset.argtypes = [ctypes.c_void_p]
        super().__init__(name or f"c:{folder}", int(sizes["OBS"]), int(sizes["STATE"]), read_manifest(folder))

    def reset(self, env) -> None:
        super().reset(env)
        self.reset_state()

    def reset_state(self) -> None:
        self.library.fluidroll_policy_reset(self.state.ctypes.data)

    def step(self, obs):
        return float(self.library.fluidroll_policy_step(self.state.ctypes.data, obs.ctypes.data))

    def __del__(self):
        shutil.rmtree(getattr(self, "_build", ""), ignore_errors=True)
