"""Teacher–student distillation by DAgger: a privileged teacher labels, a sensor-only student drives.

    python train.py --algo ppo --env FluidRollPrototype-v0 -conf agents/hyperparams/teacher/ppo.yml  # the teacher
    python -m fluidroll_env.train.distill --teacher logs/ppo/FluidRollPrototype-v0_1/best_model.zip --out runs/student
    python train.py --algo ppo --env FluidRollPrototype-v0 -i runs/student -n 200000   # optional PPO fine-tune
    python evaluate.py --env FluidRollPrototype-v0 --controllers runs/student pd pd-raw

The teacher is a model trained with ``policy: TeacherMlpPolicy`` on the privileged observation
(`fluidroll_env.envs.privileged`): the sensors and the true state, the episode's physics and
hardware and the delay line, under the same motor, latency, sensors and randomisation as the
robot. The student is PPO's ``MlpPolicy`` on the last ``frame_stack`` sensor observations (the
shipped PPO agents' input, ``agents/hyperparams/ppo.yml``, with a longer history), so it is an
ordinary PPO model: `SB3Agent` replays it, and ``train.py -i`` fine-tunes it with PPO (on the
student's own history: a continued run stacks as many observations as its model was trained on).

DAgger (Ross, Gordon & Bagnell 2011), as a short loop over the native vector env: iteration i
collects ``steps_per_iteration`` env steps in which each robot follows the teacher with
probability β_i = ``beta`` · ``beta_decay``^i and the student otherwise (β_0 = 1: iteration 0 is
behaviour cloning; after it the student drives), the teacher labels every visited observation
with its deterministic action, the labels join the data set, and the student's mean action is
fitted to all of them by least squares. The training robots are seeded as ``train.py``'s are
(1,000,000 + 10,000 × seed + i), never test or model-selection episodes.

Why not the ``imitation`` library's DAgger and BC: its release (1.0.1) requires gymnasium ~0.29 and
Stable-Baselines3 ~2.2.1, and this package runs on gymnasium ≥ 1.0 and SB3 ≥ 2.3, so it does not
install beside them; the loop here is its algorithm on the batched simulator, in a few lines.

The output folder is a run folder of ``train.py``'s layout (``<env>.zip``, ``<env>/config.yml``,
``args.yml``, ``command.txt``, ``summary.json``), written atomically, with ``distill.json``: the
loss and mean return of each iteration.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shlex
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..util.atomic import atomic_save, write_json, write_text
from ..util.seeds import training_seed

__all__ = ["DistillConfig", "distill", "main"]


@dataclass
class DistillConfig:
    """Options of one distillation (the flags of ``python -m fluidroll_env.train.distill``)."""

    teacher: str = ""
    """The teacher: a model .zip or run folder trained with policy TeacherMlpPolicy."""
    out: str = "runs/student"
    """The student's run folder (created; it must not hold a run yet)."""
    env: str = "FluidRollPrototype-v0"
    """The env id (the teacher's)."""
    seed: int = 0
    """The student's seed (its robots are seeded 1,000,000 + 10,000 × seed + i)."""
    n_envs: int = 16
    """Robots collecting at once."""
    iterations: int = 16
    """DAgger iterations (16, with ``frame_stack`` 8 and ``net_arch`` (256, 256): the best of five settings on
    tuning episodes 20,000–20,039, docs/prototype.md)."""
    steps_per_iteration: int = 32_000
    """Env steps collected per iteration (all robots together)."""
    beta: float = 1.0
    """Probability that the teacher drives in iteration 0."""
    beta_decay: float = 0.0
    """β_i = beta · beta_decay^i (0: the student drives from iteration 1 on, as in DAgger's usual form)."""
    frame_stack: int = 8
    """Sensor observations the student sees side by side (the shipped PPO agents see 4)."""
    epochs: int = 4
    """Passes over the data set per iteration."""
    batch_size: int = 1024
    """Mini-batch of the least-squares fit."""
    learning_rate: float = 1e-3
    """Adam's learning rate."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden layers of the student's actor and critic (the shipped PPO agents': 64, 64)."""
    progress: bool = True
    """Print one line per iteration."""


def _check(config: DistillConfig) -> None:
    for name in ("n_envs", "iterations", "steps_per_iteration", "frame_stack", "epochs", "batch_size"):
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"distill {name} must be a positive integer, got {value!r}")
    if not config.net_arch or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in config.net_arch):
        raise ValueError(f"distill net_arch must be one or more positive layer widths, got {config.net_arch!r}")
    for name in ("beta", "beta_decay"):
        value = getattr(config, name)
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"distill {name} must lie in [0, 1], got {value!r}")
    if not (config.learning_rate > 0 and np.isfinite(config.learning_rate)):
        raise ValueError(f"distill learning_rate must be positive, got {config.learning_rate!r}")
    if not config.teacher:
        raise ValueError("distill needs --teacher: a model trained with policy TeacherMlpPolicy")
    if os.path.isdir(config.out) and os.listdir(config.out):
        raise ValueError(f"output folder {config.out} is not empty; remove it or choose another")


def _load_teacher(path: str, device: str = "cpu"):
    from ..control.agents import resolve_agent
    from ..control.policies import TeacherActorCriticPolicy
    from .training import load_model

    source = resolve_agent(path)
    if source["algo"] != "ppo":
        raise ValueError(f"teacher {path}: a PPO model with policy TeacherMlpPolicy, not {source['algo']}")
    model = load_model("ppo", source["model"], device=device,
                       custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0})
    if not isinstance(model.policy, TeacherActorCriticPolicy):
        raise ValueError(f"teacher {source['model']} has policy {type(model.policy).__name__}, not TeacherMlpPolicy")
    return model


def distill(config: DistillConfig, argv: list[str] | None = None) -> dict:
    """Distil ``config.teacher`` into a sensor-only PPO student by DAgger; returns the run's summary."""
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecFrameStack

    from ..envs.privileged import ACTOR, CRITIC, PrivilegedVecEnv
    from ..envs.sb3 import FluidRollVecEnv

    _check(config)
    teacher = _load_teacher(config.teacher)
    th.set_num_threads(1)
    seed = training_seed(config.seed, config.n_envs)
    venv = VecFrameStack(PrivilegedVecEnv(FluidRollVecEnv(config.n_envs, config.env, seed=seed)), config.frame_stack)
    width = {key: venv.observation_space[key].shape[0] // config.frame_stack for key in (ACTOR, CRITIC)}
    if any(teacher.observation_space[key].shape != (width[key],) for key in (ACTOR, CRITIC)):
        venv.close()
        raise ValueError(f"teacher {config.teacher} observes {teacher.observation_space}, not the privileged "
                         f"observation of {config.env} (actor {width[ACTOR]}, critic {width[CRITIC]} entries)")
    plain = VecFrameStack(FluidRollVecEnv(config.n_envs, config.env, seed=seed), config.frame_stack)
    arch = list(config.net_arch)
    student = PPO("MlpPolicy", plain, seed=config.seed, device="cpu", n_steps=256, batch_size=512,
                  policy_kwargs=dict(net_arch=dict(pi=arch, vf=arch), log_std_init=-0.5))
    policy = student.policy
    optimizer = th.optim.Adam([*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()],
                              lr=config.learning_rate)
    rng = np.random.default_rng(config.seed)
    inputs, labels, history = [], [], []
    obs = venv.reset()
    steps = 0
    t0 = time.time()
    returns, episode = [], np.zeros(config.n_envs)
    for it in range(config.iterations):
        beta = config.beta * config.beta_decay ** it if it else config.beta
        for _ in range(config.steps_per_iteration // config.n_envs):
            latest = {key: obs[key][:, -width[key]:] for key in (ACTOR, CRITIC)}  # the newest frame
            label, _ = teacher.predict(latest, deterministic=True)
            label = np.clip(label, -1.0, 1.0)
            own, _ = student.predict(obs[ACTOR], deterministic=True)
            teacher_drives = rng.random(config.n_envs) < beta
            action = np.where(teacher_drives[:, None], label, own).astype(np.float32)
            inputs.append(obs[ACTOR].copy())
            labels.append(label.astype(np.float32))
            obs, rewards, dones, _ = venv.step(action)
            episode += rewards
            returns += episode[dones].tolist()
            episode[dones] = 0.0
            steps += config.n_envs
        x = th.as_tensor(np.concatenate(inputs))
        y = th.as_tensor(np.concatenate(labels))
        losses = []
        for _ in range(config.epochs):
            order = th.as_tensor(rng.permutation(len(x)))
            for start in range(0, len(x), config.batch_size):
                batch = order[start:start + config.batch_size]
                mean = policy.action_net(policy.mlp_extractor.forward_actor(policy.extract_features(
                    x[batch], policy.pi_features_extractor)))
                loss = th.mean((mean - y[batch]) ** 2)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                losses.append(float(loss.detach()))
        recent = returns[-config.n_envs:] if returns else []
        history.append({"iteration": it, "beta": beta, "samples": len(x), "loss": float(np.mean(losses[-10:])),
                        "mean_return": float(np.mean(recent)) if recent else None,
                        "seconds": round(time.time() - t0, 1)})
        if config.progress:
            h = history[-1]
            ret = "–" if h["mean_return"] is None else f"{h['mean_return']:.4f}"
            print(f"DAgger iteration {it + 1}/{config.iterations}: beta {beta:.2f}, {h['samples']:,} labels, "
                  f"loss {h['loss']:.5f}, mean return of the last episodes {ret} ({h['seconds']:.0f} s)", flush=True)
    venv.close()
    plain.close()
    student.num_timesteps = 0  # the student learned from labels; a PPO fine-tune counts its own steps
    return _save(config, student, history, steps, time.time() - t0, argv)


def _save(config: DistillConfig, student, history: list, steps: int, seconds: float, argv) -> dict:
    import yaml

    params_dir = os.path.join(config.out, config.env)
    os.makedirs(params_dir, exist_ok=True)
    arch = list(config.net_arch)
    hyperparams = {"frame_stack": config.frame_stack, "n_envs": config.n_envs, "policy": "MlpPolicy",
                   "policy_kwargs": f"dict(net_arch=dict(pi={arch}, vf={arch}), log_std_init=-0.5)"}
    args = {"algo": "ppo", "env": config.env, "seed": config.seed, "env_kwargs": {}, "n_envs": config.n_envs,
            "distill": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(config).items()}}
    write_text(os.path.join(params_dir, "config.yml"), yaml.safe_dump(hyperparams, sort_keys=True))
    write_text(os.path.join(params_dir, "args.yml"), yaml.safe_dump(args, sort_keys=True))
    command = sys.orig_argv if argv is None else ["python", "-m", "fluidroll_env.train.distill", *argv]
    write_text(os.path.join(params_dir, "command.txt"), shlex.join(command))
    path = os.path.join(config.out, f"{config.env}.zip")
    atomic_save(student.save, path, suffix=".zip")
    summary = {"env_steps": steps, "seconds": round(seconds, 1), "iterations": history, "teacher": config.teacher,
               "model": os.path.basename(path)}
    write_json(os.path.join(config.out, "distill.json"), summary)
    write_json(os.path.join(params_dir, "summary.json"),
               {"num_timesteps": 0, "env_steps_collected": steps, "seconds": round(seconds, 1),
                "model": os.path.basename(path)})
    return {"run_dir": config.out, "model_path": path, **summary}


def main(argv: list[str] | None = None) -> int:
    """The command line; returns the exit status (2 with a one-line message for a bad option)."""
    d = DistillConfig()
    p = argparse.ArgumentParser(description="Distil a privileged teacher into a sensor-only student by DAgger.")
    p.add_argument("--teacher", required=True, help="model .zip or run folder trained with policy TeacherMlpPolicy")
    p.add_argument("--out", default=d.out, help="the student's run folder")
    p.add_argument("--env", default=d.env, help="registered FluidRoll env id")
    for name in ("seed", "n_envs", "iterations", "steps_per_iteration", "frame_stack", "epochs", "batch_size"):
        p.add_argument(f"--{name.replace('_', '-')}", type=int, default=getattr(d, name))
    for name in ("beta", "beta_decay", "learning_rate"):
        p.add_argument(f"--{name.replace('_', '-')}", type=float, default=getattr(d, name))
    p.add_argument("--net-arch", type=int, nargs="+", default=list(d.net_arch), metavar="WIDTH",
                   help="hidden layer widths of the student's actor and critic")
    p.add_argument("--no-progress", action="store_true", help="print nothing per iteration")
    args = p.parse_args(argv)
    values = {k: v for k, v in vars(args).items() if k != "no_progress"}
    values["net_arch"] = tuple(values["net_arch"])
    config = DistillConfig(**values, progress=not args.no_progress)
    try:
        result = distill(config, argv=sys.argv[1:] if argv is None else argv)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"Student saved to {result['model_path']} after {result['env_steps']:,} env steps "
          f"({result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
