"""Shared fixtures of the FluidRoll test suite: building environments, running episodes, a PostgreSQL server."""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401  (registers FluidRoll-v0)

# The info entries an `Episode` keeps as arrays.
TRACE_KEYS = (
    "theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke", "x", "time",
    "motor_torque", "circulations", "upper_hemisphere",
)


class Episode:
    """The record of one episode: info entries at every control instant (reset included)."""

    def __init__(self, infos, observations, rewards, terminated, truncated):
        self.infos = infos
        self.observations = np.array(observations)
        self.rewards = np.array(rewards, dtype=float)
        self.terminated = list(terminated)
        self.truncated = list(truncated)
        self.traces = {k: np.array([info[k] for info in infos]) for k in TRACE_KEYS}

    def __getitem__(self, key):
        return self.traces[key]

    @property
    def body(self) -> np.ndarray:
        """(steps + 1, 4) array of θ, θ̇, γ, γ̇ at every control instant."""
        return np.stack([self.traces[k] for k in ("theta", "theta_dot", "gamma", "gamma_dot")], axis=1)


def run_actions(env, actions, state=None, seed=None, reset=True) -> Episode:
    """Reset ``env`` (exact start ``state`` unless None) and apply ``actions`` one per step."""
    infos, observations, rewards, terminated, truncated = [], [], [], [], []
    if reset:
        options = None if state is None else {"state": dict(state)}
        obs, info = env.reset(seed=seed, options=options)
        infos.append(info)
        observations.append(obs)
    for action in actions:
        obs, reward, term, trunc, info = env.step(np.asarray(action, dtype=np.float32).reshape(1))
        infos.append(info)
        observations.append(obs)
        rewards.append(reward)
        terminated.append(term)
        truncated.append(trunc)
    return Episode(infos, observations, rewards, terminated, truncated)


@pytest.fixture
def make_env():
    """A factory of ``gym.make("FluidRoll-v0", ...)`` environments (noise-free by default), closed afterwards."""
    envs = []

    def factory(params=None, **kwargs):
        kwargs.setdefault("reset_noise_scale", 0.0)
        if params is not None:
            kwargs["params"] = params
        env = gym.make("FluidRoll-v0", **kwargs)
        envs.append(env)
        return env

    yield factory
    for env in envs:
        env.close()


@pytest.fixture
def rollout():
    """`run_actions`: reset an env to an exact start and step it through a sequence of actions."""
    return run_actions


def deterministic_returns(model, seeds, episodes_per_seed: int = 1, env_id: str = "FluidRoll-v0",
                          **env_kwargs) -> list[float]:
    """Returns of ``model``'s deterministic policy on ``gym.make(env_id)``, reset with each seed, then
    playing ``episodes_per_seed`` episodes in a row (each next one from the env's own generator)."""
    out = []
    for seed in seeds:
        env = gym.make(env_id, **env_kwargs)
        obs, _ = env.reset(seed=seed)
        for _ in range(episodes_per_seed):
            total, done = 0.0, False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, _ = env.step(action)
                total += reward
                done = terminated or truncated
            out.append(total)
            obs, _ = env.reset()
        env.close()
    return out


@pytest.fixture
def policy_returns():
    """`deterministic_returns`: what a trained model's deterministic policy scores on single envs."""
    return deterministic_returns


@pytest.fixture
def constant_run(make_env, rollout):
    """Run the default model (or ``params``) for 200 steps at a constant torque (N·m) from the rest state."""

    def run(torque, params=None, steps=200, **kwargs):
        env = make_env(params, max_torque=abs(torque), **kwargs)
        return rollout(env, np.full((steps, 1), np.sign(torque)), state={})

    return run


# -- PostgreSQL ---------------------------------------------------------------------------------------------------
def _postgres_bin() -> str | None:
    found = shutil.which("initdb")
    if found:
        return os.path.dirname(os.path.realpath(found))
    candidates = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    return os.path.dirname(candidates[-1]) if candidates else None


@pytest.fixture(scope="session")
def postgres_url():
    """A PostgreSQL URL: ``FLUIDROLL_TEST_POSTGRES_URL``, or a throwaway server on loopback."""
    url = os.environ.get("FLUIDROLL_TEST_POSTGRES_URL")
    if url:
        yield url
        return
    try:
        import psycopg  # noqa: F401
    except ImportError:
        pytest.skip("no PostgreSQL driver: pip install -e '.[test]' installs psycopg")
    bindir = _postgres_bin()
    if bindir is None:
        pytest.skip("no PostgreSQL server: set FLUIDROLL_TEST_POSTGRES_URL (.ci/run does) or install PostgreSQL "
                    "(apt-get install postgresql) for a throwaway one")
    as_user = []
    folder = tempfile.mkdtemp(prefix="fluidroll-test-postgres.")
    Path(folder, "password").write_text("fluidroll\n")
    if os.geteuid() == 0:  # initdb and postgres refuse to run as root
        try:
            pg = pwd.getpwnam("postgres")
        except KeyError:
            shutil.rmtree(folder)
            pytest.skip("running as root and there is no 'postgres' user to run a throwaway PostgreSQL server")
        for path in (folder, os.path.join(folder, "password")):
            os.chown(path, pg.pw_uid, pg.pw_gid)
        as_user = ["runuser", "-u", "postgres", "--"]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    data = os.path.join(folder, "data")
    steps = [
        [*as_user, f"{bindir}/initdb", "-D", data, "-U", "fluidroll", f"--pwfile={folder}/password",
         "--auth=scram-sha-256"],
        [*as_user, f"{bindir}/pg_ctl", "-D", data, "-l", f"{folder}/server.log", "-w", "-t", "60", "-o",
         f"-c listen_addresses=127.0.0.1 -p {port} -k {folder}", "start"],
        [f"{bindir}/createdb", "-h", "127.0.0.1", "-p", str(port), "-U", "fluidroll", "fluidroll"],
    ]
    started = False
    try:
        for i, cmd in enumerate(steps):
            proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=120,
                                  env={**os.environ, "PGPASSWORD": "fluidroll"})
            if proc.returncode != 0:
                pytest.skip(f"a throwaway PostgreSQL server did not start ({os.path.basename(cmd[len(as_user)])}: "
                            f"{(proc.stderr or proc.stdout).strip()[-300:]})")
            started = started or i == 1
        yield f"postgresql://fluidroll:fluidroll@127.0.0.1:{port}/fluidroll"
    finally:
        if started:
            subprocess.run([*as_user, f"{bindir}/pg_ctl", "-D", data, "-m", "fast", "-w", "stop"], cwd=folder,
                           capture_output=True, timeout=60)
        shutil.rmtree(folder, ignore_errors=True)
