"""The ONNX and C exports of the shipped FluidRoll-v0 and prototype agents (the residual policy on pd-raw
among them) run in the closed-loop benchmark.

``evaluate`` (what ``evaluate.py`` runs) takes ``<file>.onnx`` and ``c:<folder>`` beside the agent's own
``.zip``; on test episodes 0–19 every episode's distance must equal the original agent's to 1e-4 m.
"""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

import fluidroll_env  # noqa: F401
from fluidroll_env.control import make_controller
from fluidroll_env.deploy.export import export_policy, load_policy
from fluidroll_env.studies.evaluation import evaluate

torch.set_num_threads(1)  # small networks: a second thread only contends (27 ms a batch against 2 ms here)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
AGENTS = [p for p in sorted(glob.glob(os.path.join(ROOT, "agents", "pretrained", "*.zip")))
          if json.load(open(p[:-4] + ".json"))["env_id"] in ("FluidRoll-v0", "FluidRollPrototype-v0")
          and not (json.load(open(p[:-4] + ".json")).get("runtime") or {}).get("needs_estimator")]
"""The shipped agents of the two envs, the residual policy on pd-raw included; the one on the particle filter is
refused by the export."""


@pytest.mark.parametrize("path", AGENTS, ids=[os.path.basename(p)[:-4] for p in AGENTS])
def test_exports_roll_as_far_as_the_agent_on_test_episodes(path, tmp_path):
    loaded = load_policy(path)
    folder = tmp_path / "export"
    export_policy(loaded, str(folder), ("onnx", "c"))
    specs = [path, str(folder / "policy.onnx"), f"c:{folder}"]
    results = evaluate(loaded.env_id, specs, episodes=20, seed=0, out=str(tmp_path / "results"), progress=False,
                       plots=False, reference_scan=False)
    runs = {c["spec"]: c for c in results["controllers"]}
    original = np.array(runs[path]["episodes"]["distance_m"])
    assert results["seeds"] == list(range(20))
    assert original.min() > 2.0  # the agent rolls: a real benchmark, not a standstill
    for spec in specs[1:]:
        got = np.array(runs[spec]["episodes"]["distance_m"])
        np.testing.assert_allclose(got, original, rtol=0, atol=1e-4, err_msg=spec)
    assert runs[specs[2]]["kind"] == "CPolicy" and runs[specs[1]]["kind"] == "OnnxPolicy"


def test_the_export_command_line_checks_and_measures(tmp_path):
    """``python -m fluidroll_env.export`` end to end: pd and pd-raw, --check against the controller, --footprint."""
    out = tmp_path / "pd"
    run = subprocess.run([sys.executable, "-m", "fluidroll_env.export", "pd-raw", "--env", "FluidRollPrototype-v0",
                          "--format", "onnx", "c", "--out", str(out), "--check", "400", "--footprint",
                          "--no-progress"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "largest |Δ action| onnx" in run.stderr
    assert "| pd-raw-FluidRollPrototype-v0 |" in run.stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["check"]["observations"] >= 400 and manifest["check"]["seeds"][0] == 0
    assert max(manifest["check"]["max_abs_action_difference"].values()) <= 1e-5
    assert manifest["footprint"]["ns_per_call"] > 0
    assert manifest["state"]["size"] == 2 and manifest["control_period_s"] == 0.02
    assert [e["name"] for e in manifest["observation"]["entries"]][:2] == ["gyro_rate", "sin_tilt"]
    assert "voltage" in manifest["action"]["meaning"]
    refused = subprocess.run([sys.executable, "-m", "fluidroll_env.export", "pd", "--env", "FluidRollPrototype-v0",
                              "--out", str(tmp_path / "no")], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert refused.returncode == 2
    assert "particle filter" in refused.stderr and "Traceback" not in refused.stderr


def test_a_bad_export_spec_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        make_controller(str(tmp_path / "missing.onnx"))
    with pytest.raises(ValueError, match="no fluidroll_policy.c"):
        make_controller(f"c:{tmp_path}")
    (tmp_path / "bad.onnx").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="cannot be loaded as an ONNX model"):
        make_controller(str(tmp_path / "bad.onnx"))
    loaded = load_policy("pd", "FluidRoll-v0")
    export_policy(loaded, str(tmp_path / "pd"), ("c",))
    import gymnasium as gym
    with pytest.raises(ValueError, match="reads 7 observation entries .*FluidRoll-v0.*shape \\(9,\\)"):
        make_controller(f"c:{tmp_path / 'pd'}").reset(gym.make("FluidRollPrototype-v0"))
