"""The public names of the first release keep working after the package was split into layers."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

import fluidroll_env

# module path of the first release → names users imported from it, and where those live now
FIRST_RELEASE = {
    "fluidroll_env.sb3": (("FluidRollVecEnv", "make_sb3_env"), "fluidroll_env.envs.sb3"),
    "fluidroll_env.controllers": (("make_controller", "PDController", "ConstantTorque", "TrajectoryOptimizer",
                                   "SB3Agent", "CONTROLLER_KINDS"), "fluidroll_env.control"),
    "fluidroll_env.tasks": (("Task", "DistanceTask", "SpeedTask", "GoalTask"), "fluidroll_env.envs.tasks"),
    "fluidroll_env.paper": (("run_study", "find_critical_torque", "run_constant_torque", "main"),
                            "fluidroll_env.studies.paper"),
}


@pytest.mark.parametrize("old", sorted(FIRST_RELEASE))
def test_first_release_module_paths_import_the_same_objects(old):
    names, new = FIRST_RELEASE[old]
    alias, real = importlib.import_module(old), importlib.import_module(new)
    for name in names:
        assert getattr(alias, name) is getattr(real, name), f"{old}.{name}"


def test_top_level_names():
    from fluidroll_env import EnvSettings, FluidRollEnv, FluidRollParams, FluidRollVectorEnv, IntegratorSettings
    from fluidroll_env.envs.sb3 import make_sb3_env

    assert fluidroll_env.make_sb3_env is make_sb3_env
    assert {"FluidRoll-v0", "FluidRollSpeed-v0", "FluidRollGoal-v0", "FluidRollRandom-v0"} <= set(
        fluidroll_env.fluidroll_ids())
    assert all(callable(c) for c in (EnvSettings, FluidRollEnv, FluidRollParams, FluidRollVectorEnv,
                                     IntegratorSettings))
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        fluidroll_env.nonexistent  # noqa: B018


@pytest.mark.parametrize("module", ["fluidroll_env.paper", "fluidroll_env.studies.paper"])
def test_the_paper_study_runs_as_a_module_under_both_names(module):
    proc = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: fluidroll-paper")
