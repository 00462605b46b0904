"""Controllers written outside the package: evaluate.py's <file>.py:<name> and <module>:<name> specs, and the
same objects through the Python API."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401
from fluidroll_env.control import PolicyController, as_controller, make_controller
from fluidroll_env.studies.evaluation import evaluate

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import evaluate as evaluate_script  # noqa: E402

ENV_ID = "FluidRoll-v0"
USER_FILE = '''
import numpy as np
from fluidroll_env.control import Controller


class Bang(Controller):
    """Full torque for the first second, then 0.2 of it."""

    def act(self, obs, info):
        return np.array([1.0 if info["time"] < 1.0 else 0.2], dtype=np.float32)


def make_bang():
    return Bang()


def proportional(obs):
    return 0.9 * obs[1]          # 0.9 cos(phi)


def with_info(obs, info):
    return [0.5 if info["time"] < 2.0 else 0.0]


def two_actions(obs):
    return np.array([0.1, 0.2])
'''


def by_hand(policy, seeds) -> list[float]:
    """Returns of ``policy(obs, info) -> action`` stepping gym.make by hand."""
    env = gym.make(ENV_ID)
    out = []
    for s in seeds:
        obs, info = env.reset(seed=s)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(np.array(policy(obs, info), dtype=np.float32).reshape(1))
            total += r
            done = term or trunc
        out.append(total)
    env.close()
    return out


@pytest.fixture
def user_file(tmp_path):
    path = tmp_path / "elsewhere" / "my_laws.py"
    path.parent.mkdir()
    path.write_text(textwrap.dedent(USER_FILE))
    return str(path)


def test_a_file_outside_the_package_in_evaluate_table(user_file, tmp_path, capsys):
    specs = [f"{user_file}:Bang", f"{user_file}:make_bang", f"{user_file}:proportional", f"{user_file}:with_info", "pd"]
    out = tmp_path / "results"
    assert evaluate_script.main(["--controllers", *specs, "--episodes", "2", "--out", str(out), "--no-progress",
                                 "--no-plots"]) == 0
    table = capsys.readouterr().out
    for spec in specs:
        assert f"| {spec} |" in table
    results = json.loads((out / "results.json").read_text())
    got = {c["spec"]: c["episodes"]["return"] for c in results["controllers"]}
    bang = by_hand(lambda obs, info: 1.0 if info["time"] < 1.0 else 0.2, [0, 1])
    assert got[specs[0]] == pytest.approx(bang, abs=1e-12) and got[specs[1]] == pytest.approx(bang, abs=1e-12)
    assert got[specs[2]] == pytest.approx(by_hand(lambda obs, info: 0.9 * obs[1], [0, 1]), abs=1e-12)
    assert got[specs[3]] == pytest.approx(by_hand(lambda obs, info: 0.5 if info["time"] < 2.0 else 0.0, [0, 1]),
                                          abs=1e-12)
    kinds = [c["kind"] for c in results["controllers"]]
    assert kinds == ["Bang", "Bang", "policy", "policy", "pd"]


def test_a_module_on_the_path_and_the_documented_example(user_file, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(user_file), ROOT]), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "evaluate.py"), "--controllers", "my_laws:proportional",
                           "examples/custom_controller.py:LeanAndHold", "examples/custom_controller.py:half_torque",
                           "--episodes", "1", "--no-progress", "--no-plots", "--out", str(tmp_path / "r")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "| my_laws:proportional |" in proc.stdout and "| lean-and-hold |" in proc.stdout
    assert "| examples/custom_controller.py:half_torque |" in proc.stdout


def test_python_api_takes_the_same_objects():
    class Half:
        def __call__(self, obs):
            return np.float32(0.5)

    results = evaluate(ENV_ID, [lambda obs: 0.5, Half, Half(), "const:0.2"], episodes=1, progress=False,
                       reference_scan=False)
    returns = [c["episodes"]["return"][0] for c in results["controllers"]]
    assert returns[0] == returns[1] == returns[2] == pytest.approx(by_hand(lambda o, i: 0.5, [0])[0], abs=1e-12)
    assert [c["kind"] for c in results["controllers"]] == ["policy"] * 3 + ["const"]
    assert isinstance(as_controller(lambda obs, info: 0.0), PolicyController)


@pytest.mark.parametrize("spec, message", [
    ("{file}:two_actions", "returned 2 values"),
    ("{file}:nothing", "has no attribute 'nothing'"),
    ("no_such_module_xyz:Law", "cannot be imported"),
    ("/no/such/file.py:Law", "does not exist"),
])
def test_bad_external_controllers_are_clear_errors(spec, message, user_file):
    spec = spec.format(file=user_file)
    with pytest.raises(ValueError, match=message):
        ctrl = make_controller(spec)
        env = gym.make(ENV_ID)
        obs, info = env.reset(seed=0)
        ctrl.reset(env)
        ctrl.act(obs, info)
