"""train.py's TensorBoard logs carry the physical diagnostics of the training episodes."""

import glob
import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(__file__), "..")


def test_tensorboard_logs_hold_distance_and_passes_per_episode(tmp_path):
    """A short PPO run with -tb logs fluidroll/ep_distance_mean and fluidroll/ep_circulations_mean."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = tmp_path / "tb"
    subprocess.run(
        [sys.executable, "train.py", "-n", "4096", "--n-envs", "8", "-f", str(tmp_path / "logs"), "-tb", str(tb),
         "--benchmark-episodes", "0", "--eval-freq", "-1", "--no-progress"],
        cwd=ROOT, check=True, capture_output=True, timeout=300,
    )
    events = glob.glob(str(tb / "**" / "events*"), recursive=True)
    assert len(events) == 1
    acc = EventAccumulator(events[0])
    acc.Reload()
    tags = acc.Tags()["scalars"]
    assert {"fluidroll/ep_distance_mean", "fluidroll/ep_circulations_mean", "rollout/ep_rew_mean"} <= set(tags)
    # The logged distance is the mean return of the same episodes: the distance task's return is the distance.
    distance = acc.Scalars("fluidroll/ep_distance_mean")[-1].value
    reward = acc.Scalars("rollout/ep_rew_mean")[-1].value
    assert abs(distance - reward) < 1e-4 * max(1.0, abs(reward))
    assert acc.Scalars("fluidroll/ep_circulations_mean")[-1].value >= 0
