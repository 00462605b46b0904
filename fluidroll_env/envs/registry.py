"""The registry: every task by name, and every env id with the task and options it stands for.

Adding a task is a new file in `tasks` and a line in each table below. ``import
fluidroll_env`` registers the ids with Gymnasium (`register_envs`); the episode length of
an id is its task's ``episode_seconds`` at the default control step.
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import register, registry

from ..physics.settings import EnvSettings
from .tasks import DistanceTask, GoalTask, HillTask, PitTask, PrototypeTask, SpeedTask, Task
from .tasks.prototype import PROTOTYPE_RANDOMIZATION, PROTOTYPE_SETTINGS

__all__ = ["TASKS", "ENV_IDS", "make_task", "register_envs", "fluidroll_spec", "fluidroll_ids", "VECTOR_ENTRY_POINT"]

TASKS: dict[str, type[Task]] = {"distance": DistanceTask, "speed": SpeedTask, "goal": GoalTask, "pit": PitTask,
                                "hill": HillTask, "prototype": PrototypeTask}
"""Task classes by name (the ``task=`` argument of every env class)."""

ENV_IDS: dict[str, dict] = {
    "FluidRoll-v0": {"task": "distance"},
    "FluidRollSpeed-v0": {"task": "speed"},
    "FluidRollGoal-v0": {"task": "goal"},
    "FluidRollRandom-v0": {"task": "distance", "randomize": "standard"},
    "FluidRollPit-v0": {"task": "pit"},
    "FluidRollHill-v0": {"task": "hill"},
    "FluidRollPrototype-v0": {"task": "prototype", "randomize": PROTOTYPE_RANDOMIZATION, **PROTOTYPE_SETTINGS},
}
"""The registered env ids and their keyword arguments."""

ENTRY_POINT = "fluidroll_env.envs.single:FluidRollEnv"
VECTOR_ENTRY_POINT = "fluidroll_env.envs.vector:FluidRollVectorEnv"


def make_task(task) -> Task:
    """A `Task` from a name (a key of `TASKS`), a `Task` instance, or None (the distance task)."""
    if task is None:
        return DistanceTask()
    if isinstance(task, Task):
        return task
    if isinstance(task, str) and task in TASKS:
        return TASKS[task]()
    raise ValueError(f"task must be one of {sorted(TASKS)} or a Task instance, got {task!r}")


def episode_steps(task: Task | type[Task], dt: float | None = None) -> int:
    """Control steps of an episode of ``task`` at control step ``dt`` (default: `EnvSettings`' dt)."""
    return int(round(task.episode_seconds / (EnvSettings().dt if dt is None else dt)))


def register_envs() -> None:
    """Register every id of `ENV_IDS` with Gymnasium (those not registered yet)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                     max_episode_steps=episode_steps(TASKS[kwargs["task"]]), kwargs=dict(kwargs))


def fluidroll_spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The registration of a FluidRoll env id; ``ValueError`` listing the registered ones for any other id."""
    try:
        spec = gym.spec(env_id)
    except gym.error.Error:
        spec = None
    if spec is None or spec.vector_entry_point != VECTOR_ENTRY_POINT:
        what = f"unknown env id {env_id!r}" if spec is None else f"{env_id!r} is not a FluidRoll environment"
        raise ValueError(f"{what}; registered FluidRoll ids: {', '.join(fluidroll_ids())}")
    return spec


def fluidroll_ids() -> list[str]:
    """The registered FluidRoll env ids (those built on `FluidRollVectorEnv`), sorted."""
    return sorted(k for k, s in registry.items() if s.vector_entry_point == VECTOR_ENTRY_POINT)
