"""Hardware in the loop, simulated: the C policy in its own process, in real time, and every fault a safe stop."""

from __future__ import annotations

import json
import os
import signal
import sys
import time

import gymnasium as gym
import pytest

import fluidroll_env  # noqa: F401
from fluidroll_env.control import compile_c, make_controller, run_episode
from fluidroll_env.deploy.export import export_policy, load_policy
from fluidroll_env.deploy.hil import ProcessLink, SerialLink, fed_back_env_kwargs, main, run_hil

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROTOTYPE_AGENT = os.path.join(ROOT, "agents", "pretrained", "ppo-FluidRollPrototype-v0.zip")

FAKE_POLICY = """
import os, sys, time
mode, at = sys.argv[1], int(sys.argv[2])
for line in sys.stdin:
    line = line.strip()
    if line == "reset":
        print("ok", flush=True)
        continue
    k = int(line.split()[0])
    if k == at:
        if mode == "die":
            os._exit(3)
        if mode == "stall":
            time.sleep(60)
        if mode == "garbage":
            print("hello there", flush=True)
            continue
        if mode == "wrong-step":
            print(f"{k + 1} 0.5", flush=True)
            continue
        if mode == "nan":
            print(f"{k} nan", flush=True)
            continue
    print(f"{k} 0.3", flush=True)
"""


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """C exports of the shipped prototype agent and of pd on FluidRoll-v0, and their policy processes."""
    root = tmp_path_factory.mktemp("hil")
    out = {}
    for name, spec, env_id in (("agent", PROTOTYPE_AGENT, None), ("pd", "pd", "FluidRoll-v0")):
        folder = root / name
        export_policy(load_policy(spec, env_id), str(folder), ("c",))
        exe = compile_c([folder / "fluidroll_policy.c", folder / "fluidroll_policy_main.c"], str(folder / "policy"))
        out[name] = (str(folder), exe)
    fake = root / "fake_policy.py"
    fake.write_text(FAKE_POLICY)
    out["fake"] = str(fake)
    return out


def test_the_c_policy_runs_a_full_prototype_episode_in_real_time(exports, tmp_path, capsys):
    folder, _ = exports["agent"]
    assert main(["--policy", folder, "--out", str(tmp_path), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "round-trip latency (ms): mean" in printed and "p99" in printed
    summary = json.loads((tmp_path / "hil.json").read_text())
    assert summary["failed"] is False and summary["steps"] == 200 and summary["latency"]["count"] == 200
    episode = summary["episodes"][0]
    assert episode["completed"] and episode["steps"] == 200
    assert episode["wall_seconds"] >= 199 * 0.02  # real time: one step per 20 ms control period
    assert 0 < summary["latency"]["p50_ms"] <= summary["latency"]["max_ms"] < summary["deadline_s"] * 1e3
    rows = (tmp_path / "hil_log.csv").read_text().splitlines()
    assert len(rows) == 201
    # The line protocol loses nothing: the closed loop rolls as far as the agent itself does.
    env = gym.make("FluidRollPrototype-v0")
    agent = make_controller(PROTOTYPE_AGENT)
    agent.prepare(env, [0])
    trajectory = run_episode(env, agent, seed=0)
    assert episode["distance"] == pytest.approx(trajectory["x"][-1] - trajectory["x"][0], abs=1e-4)


def run_fake(exports, tmp_path, mode: str, at: int = 5, **kwargs):
    env = gym.make("FluidRoll-v0")
    link = ProcessLink([sys.executable, exports["fake"], mode, str(at)])
    t0 = time.perf_counter()
    result = run_hil(env, link, out=str(tmp_path), deadline=0.3, **kwargs)
    return result, time.perf_counter() - t0, link, env


@pytest.mark.parametrize("mode, kind, message", [
    ("die", "died", "exited with status 3"),
    ("stall", "stalled", "no answer within 300.0 ms"),
    ("garbage", "garbage", "answered 'hello there' at step 5, expected '5 <action>'"),
    ("wrong-step", "garbage", "answered '6 0.5' at step 5"),
    ("nan", "garbage", "non-finite action 'nan' at step 5"),
])
def test_a_policy_that_dies_stalls_or_writes_garbage_stops_the_run_safely(exports, tmp_path, mode, kind, message):
    result, seconds, link, env = run_fake(exports, tmp_path, mode)
    assert result.failed and result.fault_kind == kind and message in result.fault
    assert result.steps == 5 and result.fault_step == 5
    assert seconds < 10  # nothing hangs: the deadline bounds the wait
    assert link.process.poll() is not None  # the policy process is gone
    summary = json.loads((tmp_path / "hil.json").read_text())
    assert summary["failed"] is True and summary["fault_kind"] == kind
    rows = (tmp_path / "hil_log.csv").read_text().splitlines()
    assert len(rows) == 1 + 5 + 1 and "motor command set to 0" in rows[-1]


def test_killing_the_c_policy_process_mid_episode_is_a_fault(exports, tmp_path):
    folder, exe = exports["pd"]
    env = gym.make("FluidRoll-v0")
    link = ProcessLink([exe])
    actions = []
    env_step = env.step
    env.step = lambda a: (actions.append(float(a[0])), env_step(a))[1]

    def kill_at_10(k, link):
        if k == 10:
            os.kill(link.pid, signal.SIGKILL)

    result = run_hil(env, link, out=str(tmp_path), deadline=0.5, on_step=kill_at_10, realtime=False)
    assert result.failed and result.fault_kind == "died" and "killed by signal 9" in result.fault
    assert result.steps == 11
    assert actions[-1] == 0.0 and len(actions) == 12 and max(abs(a) for a in actions[:-1]) > 0.5


def test_a_board_on_a_serial_line_is_driven_the_same_way(exports, tmp_path):
    """A pty stands in for the board's USB serial port: the compiled policy at its other end."""
    import subprocess
    import tty

    folder, exe = exports["pd"]
    master, slave = os.openpty()
    tty.setraw(master)
    board = subprocess.Popen([exe], stdin=master, stdout=master, stderr=subprocess.DEVNULL)
    try:
        env = gym.make("FluidRoll-v0")
        result = run_hil(env, SerialLink(os.ttyname(slave), 115200), out=str(tmp_path), realtime=False)
    finally:
        board.kill()
        board.wait()
        os.close(master)
        os.close(slave)
    assert not result.failed, result.fault
    pd = make_controller("pd")
    trajectory = run_episode(env, pd, seed=0)
    assert result.episodes[0]["distance"] == pytest.approx(trajectory["x"][-1] - trajectory["x"][0], abs=1e-4)
    with pytest.raises(Exception, match="cannot open the device"):
        SerialLink(str(tmp_path / "no-such-device"))


def test_the_measured_latency_feeds_back_into_action_delay(exports, tmp_path, capsys):
    kwargs = fed_back_env_kwargs("FluidRollPrototype-v0", {}, 0.004)
    assert kwargs["action_delay"] == pytest.approx(0.029)
    assert kwargs["randomize"]["action_delay"] == pytest.approx((0.019, 0.039))
    assert gym.make("FluidRollPrototype-v0", **kwargs).unwrapped.settings.action_delay == pytest.approx(0.029)
    folder, _ = exports["pd"]
    code = main(["--policy", folder, "--out", str(tmp_path), "--feed-latency", "--calibration-steps", "5",
                 "--no-realtime", "--no-progress"])
    assert code == 0
    summary = json.loads((tmp_path / "hil.json").read_text())
    assert summary["fed_latency_s"] > 0
    assert summary["env_kwargs"]["action_delay"] == pytest.approx(summary["fed_latency_s"])
    assert "added to action_delay" in capsys.readouterr().err


def test_bad_arguments_are_clear_errors(exports, tmp_path, capsys):
    assert main(["--policy", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "no manifest.json" in capsys.readouterr().err
    folder, _ = exports["pd"]
    assert main(["--policy", folder, "--deadline", "-1", "--out", str(tmp_path / "o")]) == 2
    assert "--deadline must be > 0" in capsys.readouterr().err
