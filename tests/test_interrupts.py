"""Faults that need a process of their own: a write killed midway, bad files and options given to the
command lines (a one-line error, exit status 2, no traceback, no run folder left), and training stopped by
SIGINT, SIGTERM or SIGKILL, then continued with -i with its step count and replay buffer."""

from __future__ import annotations

import glob
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TRAIN = str(ROOT / "train.py")
EVALUATE = str(ROOT / "evaluate.py")
PRETRAINED = ROOT / "agents" / "pretrained"
ENV_ID = "FluidRoll-v0"
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}
# A tiny but real PPO (rollouts of 64 steps x 4 envs, observation normalisation) and SAC (training from
# step 100, every step).
PPO_FAST = ["--n-envs", "4", "--hyperparams", "n_steps:64", "batch_size:64", "n_epochs:1", "normalize:True"]
SAC_FAST = ["--algo", "sac", "--n-envs", "4", "--hyperparams", "learning_starts:100", "buffer_size:100000",
            "batch_size:64", "train_freq:1", "gradient_steps:1"]


def run(args: list[str], cwd, timeout: int = 120) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, env=ENV, capture_output=True, text=True, timeout=timeout)


def wait_for(condition, timeout: float, proc: subprocess.Popen | None = None, what: str = ""):
    """Poll ``condition()`` until it is truthy (returned) or ``timeout`` s pass, or ``proc`` exits."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the process exited ({proc.returncode}) before {what}")
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


def assert_one_line_error(proc: subprocess.CompletedProcess, prog: str, *needles: str) -> str:
    """Exit status 2, no traceback, and a last stderr line ``<prog>: error: ...`` holding every needle."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith(f"{prog}: error: "), proc.stderr
    for needle in needles:
        assert needle in line, (needle, line)
    return line


def run_dirs(log_folder: Path) -> list[str]:
    return sorted(glob.glob(str(log_folder / "*" / f"{ENV_ID}_*")))


# -- a write killed midway ---------------------------------------------------------------------------

WRITER = textwrap.dedent("""
    import sys, time
    from fluidroll_env.util.atomic import atomic_save, atomic_write

    CHUNK = b"x" * (1 << 19)

    def slowly(f):
        for _ in range(200):  # 100 MB over 10 s: the parent kills it long before the end
            f.write(CHUNK)
            f.flush()
            time.sleep(0.05)

    path = sys.argv[2]
    if sys.argv[1] == "atomic_write":
        with atomic_write(path, "wb") as f:
            slowly(f)
    else:
        def save(tmp):  # a library that writes the file itself, as SB3's model.save does
            with open(tmp, "wb") as f:
                slowly(f)

        atomic_save(save, path, suffix=".zip")
""")


@pytest.mark.parametrize("writer", ["atomic_write", "atomic_save"])
def test_sigkill_in_the_middle_of_a_write_keeps_the_previous_file(writer, tmp_path):
    """SIGKILL while a large file is being written leaves the previous file whole under its name; the
    partial data is only in a hidden temporary file beside it, which no loader picks up."""
    target = tmp_path / "rl_model_4096_steps.zip"
    target.write_bytes(b"the previous, complete checkpoint")
    proc = subprocess.Popen([sys.executable, "-c", WRITER, writer, str(target)], cwd=tmp_path, env=ENV)
    try:
        def partial():
            temps = [p for p in tmp_path.iterdir() if p != target]
            return temps if temps and temps[0].stat().st_size >= 2 << 19 else None

        temps = wait_for(partial, 60, proc, "the temporary file to grow")
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert target.read_bytes() == b"the previous, complete checkpoint"
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == [target.name]
    assert len(temps) == 1 and temps[0].name.startswith(f".{target.name}.") and ".tmp" in temps[0].name


# -- bad files and options on the command lines ----------------------------------------------------------


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A folder of broken inputs: truncated and foreign models, a SAC model, a malformed YAML file, a run
    folder without a model, and one whose replay buffer is truncated."""
    root = tmp_path_factory.mktemp("bad-files")
    data = (PRETRAINED / "ppo-FluidRoll-v0.zip").read_bytes()
    (root / "truncated.zip").write_bytes(data[: len(data) // 2])
    import zipfile

    with zipfile.ZipFile(root / "foreign.zip", "w") as archive:
        archive.writestr("notes.txt", "not a model")
    shutil.copy(PRETRAINED / "sac-FluidRoll-v0.zip", root / "sac.zip")
    (root / "bad.yml").write_text("FluidRoll-v0:\n  n_envs: [4\n  gamma: 0.99\n")
    (root / "empty_run").mkdir()
    bad_buffer = root / "bad_buffer_run"
    bad_buffer.mkdir()
    shutil.copy(PRETRAINED / "sac-FluidRoll-v0.zip", bad_buffer / f"{ENV_ID}.zip")
    (bad_buffer / "replay_buffer.pkl").write_bytes(b"\x80\x04\x95\x10\x00")  # a pickle cut after 5 bytes
    return root


TRAIN_ERRORS = {
    "unknown-env": (["--env", "FluidRol-v0"], ["'FluidRol-v0'", "FluidRoll-v0", "FluidRollGoal-v0"]),
    "non-fluidroll-env": (["--env", "CartPole-v1"], ["CartPole-v1", "FluidRollSpeed-v0"]),
    "unknown-algo": (["--algo", "dqn"], ["'dqn'", "ppo", "sac", "td3", "a2c"]),
    "pair-without-colon": (["--hyperparams", "learning_rate"], ["'learning_rate'", "key:value"]),
    "not-a-literal": (["--env-kwargs", "max_torque:(1,"], ["'(1,'", "max_torque", "literal"]),
    "unknown-hyperparam": (["--hyperparams", "learning_rat:1e-3"], ["learning_rat", "learning_rate", "n_steps"]),
    "unknown-env-kwarg": (["--env-kwargs", "max_torq:1e-3"], ["max_torq", "max_torque", "params"]),
    "unknown-param": (["--env-kwargs", "params:{'core_mas': 0.3}"], ["core_mas", "core_mass"]),
    "bad-yaml": (["-conf", "bad.yml"], ["bad.yml", "line 3"]),
    "truncated-model": (["-i", "truncated.zip"], ["truncated.zip", "truncated or foreign"]),
    "foreign-model": (["-i", "foreign.zip"], ["foreign.zip", "no item named 'data'"]),
    "other-algorithm": (["-i", "sac.zip"], ["sac.zip", "SAC", "--algo sac"]),
    "missing-run-folder": (["-i", "logs/ppo/FluidRoll-v0_7"], ["logs/ppo/FluidRoll-v0_7", "does not exist"]),
    "run-folder-without-model": (["-i", "empty_run"], ["empty_run", f"{ENV_ID}.zip", "checkpoint"]),
    "truncated-replay-buffer": (["--algo", "sac", "-i", "bad_buffer_run"],
                                ["bad_buffer_run/replay_buffer.pkl", "cannot be loaded"]),
}


@pytest.mark.parametrize("case", list(TRAIN_ERRORS), ids=list(TRAIN_ERRORS))
def test_train_rejects_bad_input_in_one_line_and_leaves_no_run_folder(case, files, tmp_path):
    """train.py: every bad option or file is a one-line error naming it (and the valid choices), exit
    status 2, and no run folder is left in the log folder."""
    args, needles = TRAIN_ERRORS[case]
    logs = tmp_path / "logs"
    proc = run([sys.executable, TRAIN, "-f", str(logs), "-n", "256", "--no-progress", *args], cwd=files)
    assert_one_line_error(proc, "train.py", *needles)
    assert run_dirs(logs) == []


EVALUATE_ERRORS = {
    "unknown-env": (["--env", "FluidRol-v0", "--controllers", "zero"], ["'FluidRol-v0'", "FluidRoll-v0"]),
    "unknown-controller": (["--controllers", "pid"], ["'pid'", "const:best", "paper-exp", "optimal"]),
    "unknown-option": (["--controllers", "pd:kq=1"], ["kq=1", "kp", "kd", "max_lean"]),
    "bad-torque": (["--controllers", "const:fast"], ["const:fast", "mN·m"]),
    "truncated-model": (["--controllers", "truncated.zip"], ["truncated.zip", "truncated or foreign"]),
    "foreign-model": (["--controllers", "foreign.zip"], ["foreign.zip", "not a Stable-Baselines3 model"]),
    "missing-run-folder": (["--controllers", "logs/ppo/FluidRoll-v0_7"], ["FluidRoll-v0_7", "no such file"]),
    "run-folder-without-model": (["--controllers", "empty_run"], ["empty_run", "best_model.zip"]),
    "unknown-env-kwarg": (["--controllers", "zero", "--env-kwargs", "max_torq:1e-3"], ["max_torq", "max_torque"]),
    "pair-without-colon": (["--controllers", "zero", "--env-kwargs", "max_torque"], ["key:value"]),
}


@pytest.mark.parametrize("case", list(EVALUATE_ERRORS), ids=list(EVALUATE_ERRORS))
def test_evaluate_rejects_bad_input_in_one_line(case, files, tmp_path):
    """evaluate.py: a bad env id, controller spec, model file or env keyword is a one-line error naming it
    (and the valid choices), exit status 2, and nothing is written."""
    args, needles = EVALUATE_ERRORS[case]
    out = tmp_path / "results"
    proc = run([sys.executable, EVALUATE, "--episodes", "1", "--no-progress", "--out", str(out), *args], cwd=files)
    assert_one_line_error(proc, "evaluate.py", *needles)
    assert not out.exists()


PAPER_ERRORS = {
    "bad-switch": (["--params", "pipe_reynolds_speed=pum"], ["'pum'", "'core'", "'pump'"]),
    "unknown-param": (["--params", "core_mas=0.3"], ["core_mas", "core_mass", "screw_lead"]),
    "pair-without-value": (["--params", "core_mass"], ["core_mass", "NAME=VALUE"]),
    "out-is-a-file": (["--out", "bad.yml"], ["bad.yml", "not a folder"]),
    "too-extreme-to-integrate": (["--params", "screw_lead=1e-9", "--torques", "0.3", "--initial-rates", "0",
                                  "--scan-points", "2", "--no-figures"], ["numerical error", "too extreme"]),
}


@pytest.mark.parametrize("case", list(PAPER_ERRORS), ids=list(PAPER_ERRORS))
def test_paper_rejects_bad_input(case, files, tmp_path):
    """python -m fluidroll_env.studies.paper: bad parameters exit with status 2 and a message naming them and the
    valid choices; parameters too extreme to integrate are an error, not a report of cut-short runs."""
    args, needles = PAPER_ERRORS[case]
    args = args if "--out" in args else ["--out", str(tmp_path / "out"), *args]
    proc = run([sys.executable, "-m", "fluidroll_env.studies.paper", "--no-progress", *args], cwd=files)
    assert_one_line_error(proc, "fluidroll-paper", *needles)
    assert not (tmp_path / "out" / "results.json").exists()


# -- training stopped by a signal, then continued ----------------------------------------------------------


def start_training(args: list[str], cwd: Path) -> subprocess.Popen:
    out, err = open(cwd / "stdout.txt", "w"), open(cwd / "stderr.txt", "w")  # noqa: SIM115 - closed by the OS
    return subprocess.Popen([sys.executable, TRAIN, "--no-progress", "--eval-freq", "0", "--benchmark-episodes",
                             "0", *args], cwd=cwd, env=ENV, stdout=out, stderr=err)


def checkpoints(run_dir: Path) -> list[int]:
    """Steps of the complete checkpoints in a run folder, ascending."""
    return sorted(int(m.group(1)) for p in run_dir.iterdir() if (m := re.fullmatch(r"rl_model_(\d+)_steps\.zip",
                                                                                    p.name)))


def stop(proc: subprocess.Popen, signum: int, run_dir: Path, wanted: int = 1) -> None:
    """Send ``signum`` once the run has written ``wanted`` checkpoints (it is training), and wait for the end."""
    try:
        wait_for(lambda: run_dir.is_dir() and len(checkpoints(run_dir)) >= wanted, 90, proc, "a checkpoint")
        proc.send_signal(signum)
        proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / ENV_ID / "summary.json").read_text())


def normalisation_count(path: Path) -> float:
    """How many observations the saved VecNormalize statistics have seen."""
    import pickle

    with open(path, "rb") as f:
        return float(pickle.load(f).obs_rms.count)


def test_sigint_saves_ppo_and_the_printed_command_continues_it(tmp_path):
    """SIGINT mid-training saves the model and its normalisation statistics and prints a runnable
    'Continue with:' command that names the non-default log folder (here with a space); it continues the
    run with the step count and the statistics carried over."""
    logs = "runs here"
    proc = start_training(["-f", logs, "-n", "1000000", "--save-freq", "256", *PPO_FAST], tmp_path)
    run_dir = tmp_path / logs / "ppo" / f"{ENV_ID}_1"
    stop(proc, signal.SIGINT, run_dir)
    stdout = (tmp_path / "stdout.txt").read_text()
    assert proc.returncode == 130, stdout + (tmp_path / "stderr.txt").read_text()
    assert "Traceback" not in (tmp_path / "stderr.txt").read_text()
    steps = int(re.search(r"Interrupted at step ([\d,]+)", stdout).group(1).replace(",", ""))
    assert steps > 0 and summary(run_dir)["interrupted"] is True and summary(run_dir)["num_timesteps"] == steps

    from stable_baselines3 import PPO

    model_path = run_dir / f"{ENV_ID}.zip"
    assert PPO.load(model_path, device="cpu").num_timesteps == steps
    seen = normalisation_count(run_dir / ENV_ID / "vecnormalize.pkl")
    # Every counted step's observations and the first reset's (and those of the step the signal cut short).
    assert steps + 4 <= round(seen) <= steps + 8
    assert (run_dir / f"rl_model_vecnormalize_{checkpoints(run_dir)[0]}_steps.pkl").is_file()

    line = next(ln for ln in stdout.splitlines() if ln.startswith("Continue with: "))
    command = shlex.split(line[len("Continue with: "):])
    assert command[:2] == ["python", TRAIN]
    assert command[command.index("-f") + 1] == logs
    assert (tmp_path / command[command.index("-i") + 1]).resolve() == model_path.resolve()
    assert int(command[command.index("-n") + 1]) == 1000000 - steps
    # Run it as printed, with a shorter budget (the last -n wins).
    proc = run([sys.executable, *command[1:], "-n", "512", "--benchmark-episodes", "0"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"from step {steps:,}" in proc.stdout
    new_run = tmp_path / logs / "ppo" / f"{ENV_ID}_2"
    continued = summary(new_run)
    assert continued["start_timesteps"] == steps and continued["num_timesteps"] == steps + 512
    assert normalisation_count(new_run / ENV_ID / "vecnormalize.pkl") == pytest.approx(seen + 4 + 512, abs=0.01)


def replay_buffer_size(model_path: Path, buffer_path: Path) -> tuple[int, int]:
    """(num_timesteps of the SAC model, transitions in the replay buffer, all envs together)."""
    from stable_baselines3 import SAC

    model = SAC.load(model_path, device="cpu")
    model.load_replay_buffer(buffer_path)
    return model.num_timesteps, model.replay_buffer.size() * model.replay_buffer.n_envs


def continue_sac(run_dir: Path, cwd: Path) -> subprocess.CompletedProcess:
    """``train.py -i <run_dir> -n 200`` with the fast SAC settings; asserts that it succeeds."""
    proc = run([sys.executable, TRAIN, "--no-progress", "--eval-freq", "0", "--benchmark-episodes", "0", "-f", "logs",
                "-i", str(run_dir), "-n", "200", *SAC_FAST], cwd=cwd)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def test_sigterm_saves_sac_with_its_replay_buffer_and_continues(tmp_path):
    """SIGTERM mid-training saves the SAC model and its replay buffer; -i <run folder> continues with both:
    the new buffer holds the old transitions and the new ones."""
    proc = start_training(["-f", "logs", "-n", "1000000", "--save-freq", "200", *SAC_FAST], tmp_path)
    run_dir = tmp_path / "logs" / "sac" / f"{ENV_ID}_1"
    stop(proc, signal.SIGTERM, run_dir)
    assert proc.returncode == 130, (tmp_path / "stderr.txt").read_text()
    steps, stored = replay_buffer_size(run_dir / f"{ENV_ID}.zip", run_dir / "replay_buffer.pkl")
    # SB3 counts a step before it stores it: a signal in between leaves that one step out.
    assert steps == summary(run_dir)["num_timesteps"] > 0 and stored in (steps, steps - 4)
    stdout = (tmp_path / "stdout.txt").read_text()
    assert "-f logs" not in stdout and "Continue with: python" in stdout  # the default log folder is not repeated

    proc = continue_sac(run_dir, tmp_path)
    assert f"Continuing {run_dir / ENV_ID}.zip from step {steps:,}" in proc.stdout
    new_run = tmp_path / "logs" / "sac" / f"{ENV_ID}_2"
    assert replay_buffer_size(new_run / f"{ENV_ID}.zip", new_run / "replay_buffer.pkl") == (steps + 200, stored + 200)


def test_sigkill_continues_from_the_last_checkpoint_with_its_replay_buffer(tmp_path):
    """A SIGKILLed run has no final model; -i <run folder> picks its latest checkpoint and that
    checkpoint's replay buffer, and carries on from its step count."""
    proc = start_training(["-f", "logs", "-n", "1000000", "--save-freq", "200", *SAC_FAST], tmp_path)
    run_dir = tmp_path / "logs" / "sac" / f"{ENV_ID}_1"
    stop(proc, signal.SIGKILL, run_dir, wanted=2)
    assert proc.returncode == -signal.SIGKILL
    assert not (run_dir / f"{ENV_ID}.zip").exists() and not (run_dir / ENV_ID / "summary.json").exists()
    last = checkpoints(run_dir)[-1]
    checkpoint = run_dir / f"rl_model_{last}_steps.zip"
    buffer = run_dir / f"rl_model_replay_buffer_{last}_steps.pkl"
    assert replay_buffer_size(checkpoint, buffer) == (last, last)

    proc = continue_sac(run_dir, tmp_path)
    assert f"Continuing {checkpoint} from step {last:,}" in proc.stdout
    new_run = tmp_path / "logs" / "sac" / f"{ENV_ID}_2"
    assert replay_buffer_size(new_run / f"{ENV_ID}.zip", new_run / "replay_buffer.pkl") == (last + 200, last + 200)
