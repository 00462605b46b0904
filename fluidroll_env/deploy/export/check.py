"""Check an export against the controller it came from, on observations recorded from test episodes.

`record` runs the original controller (the `SB3Agent` or `PDController` that ``evaluate.py``
runs) through episodes ``env.reset(seed=seed + j)`` and keeps every observation it saw and the
action it chose; `replay` feeds those observations, episode by episode from a zero state, to an
exported policy (`OnnxPolicy`, `CPolicy`), and `max_deviation` is the largest |Δ action|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...util.progress import progress_bar

__all__ = ["RecordedEpisode", "record", "replay", "max_deviation"]


@dataclass
class RecordedEpisode:
    """One episode's observations (T, obs_size) and the original controller's actions (T,)."""

    seed: int
    observations: np.ndarray
    actions: np.ndarray


def record(env, controller, observations: int, seed: int = 0, progress: bool = False) -> list[RecordedEpisode]:
    """At least ``observations`` observations: whole episodes from seeds ``seed``, ``seed + 1``, … (test seeds)."""
    episodes, total = [], 0
    bar = progress_bar(observations, "recording", progress, unit="obs")
    try:
        while total < observations:
            s = seed + len(episodes)
            obs, info = env.reset(seed=s)
            controller.reset(env)
            seen, acts = [], []
            while True:
                action = controller.act(obs, info)
                seen.append(np.asarray(obs, dtype=np.float32).copy())
                acts.append(float(np.asarray(action).reshape(-1)[0]))
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            episodes.append(RecordedEpisode(s, np.array(seen), np.array(acts)))
            total += len(seen)
            bar.update(len(seen))
    finally:
        bar.close()
    return episodes


def replay(policy, episodes: list[RecordedEpisode], env) -> list[np.ndarray]:
    """The exported ``policy``'s actions on every recorded episode, its state reset at each episode's start.

    An `OnnxPolicy` runs the episodes as one batch (one call per time step).
    """
    run_batch = getattr(policy, "run_batch", None)
    if run_batch is not None:
        out = [np.zeros(len(e.actions), dtype=np.float32) for e in episodes]
        longest = max(len(e.actions) for e in episodes)
        state = np.zeros((len(episodes), policy.state_size), dtype=np.float32)
        obs = np.zeros((len(episodes), policy.obs_size), dtype=np.float32)
        for t in range(longest):
            for j, e in enumerate(episodes):
                obs[j] = e.observations[min(t, len(e.actions) - 1)]
            actions, state = run_batch(obs, state)
            for j, e in enumerate(episodes):
                if t < len(e.actions):
                    out[j][t] = actions[j]
        return out
    out = []
    for e in episodes:
        env.reset(seed=e.seed)
        policy.reset(env)
        out.append(np.array([policy.step(np.ascontiguousarray(o, dtype=np.float32)) for o in e.observations]))
    return out


def max_deviation(policy, episodes: list[RecordedEpisode], env) -> float:
    """The largest |exported action − original action| over every recorded observation."""
    got = replay(policy, episodes, env)
    return float(max(np.max(np.abs(g - e.actions)) for g, e in zip(got, episodes)))
