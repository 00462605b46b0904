"""Export a controller spec (a trained agent, or ``pd``/``pd-raw``) to ONNX, TorchScript or C, with a manifest.

A residual policy exports with its classical controller inside (``source.residual`` names it)
where that controller needs no particle filter: on ``pd-raw``, or on ``pd`` where the env
observes the state.

`load_policy` turns a spec into its `Program` and the env it was trained on; `export_policy`
writes the chosen formats into a folder together with ``manifest.json``:

    {"schema": "fluidroll-export/1", "formats": [...], "files": {...},
     "source": {"spec", "kind": "sb3" | "pd", "algo", "model", "sha256", "program_sha256",
                "residual", "residual_scale"},
     "env_id", "env_kwargs", "settings": {...}, "control_period_s": dt,
     "observation": {"size", "entries": [{"index", "name", "unit"}]},
     "action": {"size": 1, "low": -1, "high": 1, "meaning": ...},
     "state": {"size", "parts": [...], "reset": "zero at every episode's start"},
     "interface": {...}, "footprint": {...}}
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import os
import tempfile

import gymnasium as gym

from ...control import PDController, SB3Agent, make_controller
from ...control.exported import compile_c
from ...util.atomic import write_json, write_text
from .c_code import BENCH, HEADER, MAIN, SOURCE, c_sources
from .graph import ONNX_OPSET, write_onnx, write_torchscript
from .program import LSTM, ExportError, PDLaw, Program, Stack, from_pd, from_sb3

__all__ = ["FORMATS", "LoadedPolicy", "load_policy", "export_policy", "observation_units", "MANIFEST_SCHEMA"]

FORMATS = ("onnx", "torchscript", "c")
"""The export formats: ``policy.onnx``, ``policy.pt`` and the C pair (with its host programs)."""
MANIFEST_SCHEMA = "fluidroll-export/1"

_UNITS = {
    "sin_phi": "1: sin φ, φ = θ + γ the core's absolute angle", "cos_phi": "1: cos φ",
    "theta_dot": "10 rad/s per unit: the carrier's rate θ̇", "gamma_dot": "10 rad/s per unit: the core's rate γ̇",
    "rod_position": "L_T per unit: the pump rod's position D_L", "rod_velocity": "0.25 m/s per unit: the rod's speed",
    "stroke": "±1: the stroke's direction s", "gyro_rate": "10 rad/s per unit: the gyro (carrier rate, with bias)",
    "sin_tilt": "1: sin of the carrier's tilt (accelerometer)", "cos_tilt": "1: cos of the tilt",
    "sin_hall": "1: sin of the Hall angle (core relative to the carrier)", "cos_hall": "1: cos of the Hall angle",
    "rod_rate": "0.25 m/s per unit: the encoder's rate", "last_command": "1: the last command sent (action units)",
}


def observation_units(name: str) -> str:
    """What one observation entry is and its unit (the task's own entries: see the task's docs page)."""
    if name.startswith("rod_position") and name not in _UNITS:
        return _UNITS["rod_position"]
    return _UNITS.get(name, "scaled, see the task's page in docs/tasks.md")


@dataclasses.dataclass
class LoadedPolicy:
    """A spec read for export: its `Program`, the controller it came from and what it was trained on."""

    spec: str
    program: Program
    controller: object
    env_id: str
    env_kwargs: dict
    env: object
    source: dict


def _sha256(paths) -> str:
    h = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def _recorded_env(model_path: str) -> tuple[str | None, dict]:
    """The env id and kwargs in the JSON beside a shipped agent (``agents/pretrained/<name>.json``)."""
    path = model_path[:-4] + ".json" if model_path.endswith(".zip") else None
    if path and os.path.isfile(path):
        try:
            with open(path, encoding="utf-8") as f:
                data = json.load(f)
        except ValueError:
            return None, {}
        if isinstance(data, dict) and isinstance(data.get("env_id"), str):
            return data["env_id"], dict(data.get("env_kwargs") or {})
    return None, {}


def load_policy(spec: str, env_id: str | None = None, env_kwargs: dict | None = None) -> LoadedPolicy:
    """Read ``spec`` for export: an agent (``.zip``, ``<algo>:<zip>``, a run folder), ``pd`` or ``pd-raw``.

    An agent's env is the one its run or its JSON records, else ``env_id``; a ``pd`` law's is
    ``env_id`` (default ``FluidRoll-v0``). Raises ``ValueError`` (`ExportError`) for anything that
    cannot be exported, saying why.
    """
    kind = spec.partition(":")[0]
    controller = make_controller(spec)
    if isinstance(controller, PDController) and kind in ("pd", "pd-raw", "pd-estimator"):
        env_id = env_id or "FluidRoll-v0"
        env_kwargs = dict(env_kwargs or {})
        source = {"spec": spec, "kind": "pd", "algo": None, "model": None,
                  "sha256": hashlib.sha256(spec.encode()).hexdigest()}
    elif isinstance(controller, SB3Agent):
        recorded, recorded_kwargs = (controller.source["env_id"], controller.source["env_kwargs"] or {})
        if recorded is None:
            recorded, recorded_kwargs = _recorded_env(controller.source["model"])
        if recorded is None and env_id is None:
            raise ExportError(f"{spec}: no record of the env it was trained on (no run folder, no JSON beside it); "
                              "name it with --env")
        env_id = recorded or env_id
        env_kwargs = {**recorded_kwargs, **(env_kwargs or {})}
        files = [controller.source["model"]] + ([controller.source["normalization"]]
                                                if controller.source["normalization"] else [])
        source = {"spec": spec, "kind": "sb3", "algo": controller.algo, "model": controller.source["model"],
                  "normalization": controller.source["normalization"], "sha256": _sha256(files),
                  "num_timesteps": int(controller.model.num_timesteps),
                  "residual": None if controller.residual is None else controller.residual.spec,
                  "residual_scale": None if controller.residual is None else controller.residual.scale}
    else:
        raise ExportError(f"{spec}: only trained agents and the pd laws (pd, pd-raw) are exported, not a "
                          f"{type(controller).__name__}")
    try:
        env = gym.make(env_id, **env_kwargs)
    except Exception as exc:
        raise ExportError(f"{spec}: cannot build its env {env_id} with {env_kwargs}: {exc}") from None
    env.reset(seed=0)
    controller.reset(env)
    obs_size = int(env.observation_space.shape[0])
    program = from_pd(controller, env) if source["kind"] == "pd" else from_sb3(controller, obs_size)
    source["program_sha256"] = program.digest()
    return LoadedPolicy(spec, program, controller, env_id, env_kwargs, env, source)


def _state_parts(program: Program) -> list[dict]:
    parts = []
    for op in program.ops:
        if isinstance(op, Stack):
            seen = "observations" if op.n == program.obs_size else "observations, each with the classical command"
            parts.append({"what": f"frame stack: the last {op.k} {seen}, oldest first", "offset": op.offset,
                          "size": op.n * op.k})
        elif isinstance(op, LSTM):
            parts.append({"what": "LSTM hidden state h, then cell state c", "offset": op.offset,
                          "size": 2 * op.hidden})
        elif isinstance(op, PDLaw) and op.state_size:
            parts.append({"what": "pd-raw: has a last Hall angle (0/1), the last Hall angle (rad)",
                          "offset": op.offset, "size": op.state_size})
    return parts


def manifest(loaded: LoadedPolicy, formats, files: dict) -> dict:
    """The manifest of an export of ``loaded`` (see the module docstring)."""
    base = loaded.env.unwrapped
    settings = base.settings
    names = list(base.core.observation_names)
    motor = settings.motor == "dc"
    meaning = ("the motor voltage as a fraction of the supply (−1 … 1; the sign sets the valves)" if motor else
               f"the motor torque as a fraction of max_torque = {base.max_torque * 1e3:g} mN·m (−1 … 1)")
    program = loaded.program
    return {
        "schema": MANIFEST_SCHEMA,
        "formats": list(formats), "files": files,
        "description": program.description,
        "source": loaded.source,
        "env_id": loaded.env_id, "env_kwargs": loaded.env_kwargs,
        "settings": {k: v for k, v in dataclasses.asdict(settings).items()
                     if isinstance(v, (int, float, str, bool)) or v is None},
        "control_period_s": float(base.dt),
        "observation": {"size": program.obs_size, "entries": [
            {"index": i, "name": n, "unit": observation_units(n)} for i, n in enumerate(names)]},
        "action": {"size": 1, "low": -1.0, "high": 1.0, "meaning": meaning, "deterministic": True},
        "state": {"size": program.state_size, "stored_size": max(program.state_size, 1),
                  "parts": _state_parts(program), "reset": "all zeros at every episode's start"},
        "interface": {"c": {"header": HEADER, "source": SOURCE, "state_type": "fluidroll_policy_state",
                            "reset": "void fluidroll_policy_reset(fluidroll_policy_state *state)",
                            "step": "float fluidroll_policy_step(fluidroll_policy_state *state, const float obs[N])"},
                      "onnx": {"inputs": {"obs": ["batch", program.obs_size],
                                          "state": ["batch", max(program.state_size, 1)]},
                               "outputs": {"action": ["batch", 1], "state_out": ["batch", max(program.state_size, 1)]},
                               "opset": ONNX_OPSET}},
        "footprint": program.footprint(),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def export_policy(loaded: LoadedPolicy, out: str, formats=FORMATS) -> dict:
    """Write ``loaded`` in ``formats`` into the folder ``out``, with ``manifest.json``; returns the manifest.

    The C pair is compiled once here (``cc -std=c99 -O2 -Wall -Wextra -Werror``), so that an export
    that would not build on the board's toolchain fails now, naming the compiler's message.
    """
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise ExportError(f"unknown export format(s) {unknown}; formats: {', '.join(FORMATS)}")
    os.makedirs(out, exist_ok=True)
    files = {}
    program = loaded.program
    if "onnx" in formats:
        write_onnx(program, os.path.join(out, "policy.onnx"))
        files["onnx"] = "policy.onnx"
    if "torchscript" in formats:
        write_torchscript(program, os.path.join(out, "policy.pt"))
        files["torchscript"] = "policy.pt"
    if "c" in formats:
        comment = (f"FluidRoll policy for {loaded.env_id}: {program.description}. Written by "
                   f"python -m fluidroll_env.export; manifest.json says what each input is.")
        for name, text in c_sources(program, comment, float(loaded.env.unwrapped.dt)).items():
            write_text(os.path.join(out, name), text)
        with tempfile.TemporaryDirectory() as build:
            compile_c([os.path.join(out, SOURCE), os.path.join(out, MAIN)], os.path.join(build, "policy"))
        files["c"] = [HEADER, SOURCE]
        files["c_host_programs"] = {"hil": MAIN, "bench": BENCH}
    data = manifest(loaded, formats, files)
    write_json(os.path.join(out, "manifest.json"), data)
    return data
