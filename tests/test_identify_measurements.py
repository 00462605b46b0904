"""The measurement format of system identification: reading, writing, and a one-line error for every bad file."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference

from fluidroll_env import FluidRollParams
from fluidroll_env.studies.identify import MeasurementError, Run, load_runs, read_runs, simulate, write_runs

HEADER = "time,torque,theta,rod_position"
GOOD_ROWS = ["0.00,0.0003,0.0,0.0", "0.01,0.0003,0.001,0.0001", "0.02,0.0003,0.003,0.0003", "0.03,0.0003,0.006,0.0007"]


def write(tmp_path, text: str, name: str = "run.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_round_trip_of_several_runs(tmp_path):
    """write_runs then read_runs gives back every run: times, torques, channels, gaps in a channel, noise, start."""
    t = np.array([0.0, 0.01, 0.02, 0.03])
    a = Run("a", t, [3e-4, 3e-4, 2e-4, 2e-4],
            {"theta": [0.0, 1e-3, np.nan, 6e-3], "rod_position": [0, 1e-4, 3e-4, 7e-4]},
            sigma={"theta": [5e-3] * 4}, initial={"theta_dot": 0.5, "stroke": -1.0})
    b = Run("b", t + 7.0, [1e-4] * 4, {"phi": [0.0, 0.1, 0.2, 0.3]})
    path = tmp_path / "runs.csv"
    write_runs(path, [a, b], comments=["two runs"])
    got = read_runs(path)
    assert [r.name for r in got] == ["runs:a", "runs:b"]
    for want, have in zip((a, b), got):
        assert np.array_equal(have.time, want.time) and np.array_equal(have.torque, want.torque)
        assert set(have.measured) == set(want.measured)
        for c in want.measured:
            assert np.array_equal(have.measured[c], want.measured[c], equal_nan=True)
        assert {c: list(v) for c, v in have.sigma.items()} == {c: list(v) for c, v in want.sigma.items()}
        assert have.initial == want.initial and have.source == str(path)
    assert got[0].channels == ("theta", "rod_position") and got[1].channels == ("phi",)


def test_torque_in_millinewton_metres_and_comments(tmp_path):
    """torque_mNm is read in mN·m; '#' lines and blank lines are skipped; a file without a run column is one run."""
    path = write(tmp_path, "# a comment\n\ntime,torque_mNm,theta\n0,0.3,0\n# mid-file comment\n0.02,0.25,0.01\n")
    (run,) = read_runs(path)
    assert run.name == "run" and run.torque == pytest.approx([3e-4, 2.5e-4]) and run.duration == 0.02


BAD_FILES = {
    "not-a-number": (f"{HEADER}\n0,3e-4,0,0\n0.01,3e-4,abc,0\n", "line 3, column 'theta'", "not a number"),
    "infinite": (f"{HEADER}\n0,3e-4,0,0\n0.01,3e-4,inf,0\n", "line 3, column 'theta'", "not a finite number"),
    "empty-time": (f"{HEADER}\n0,3e-4,0,0\n,3e-4,0.1,0\n", "line 3, column 'time'", "empty"),
    "empty-torque": (f"{HEADER}\n0,3e-4,0,0\n0.01,,0.1,0\n", "line 3, column 'torque'", "empty"),
    "time-goes-back": (f"{HEADER}\n0,3e-4,0,0\n0.01,3e-4,0,0\n0.01,3e-4,0,0\n", "line 4, column 'time'",
                       "strictly increase"),
    "gap": (f"{HEADER}\n" + "\n".join(GOOD_ROWS) + "\n0.5,3e-4,0.1,0.01\n", "line 6, column 'time'", "gap of 0.47 s"),
    "unknown-column": ("time,torque,thta\n0,3e-4,0\n", "line 1, column 3 'thta'", "unknown column"),
    "duplicate-column": ("time,torque,theta,theta\n0,3e-4,0,0\n", "line 1, column 'theta'", "twice"),
    "no-torque": ("time,theta\n0,0\n0.01,0\n", "line 1", "motor torque column"),
    "two-torques": ("time,torque,torque_mNm,theta\n0,3e-4,0.3,0\n", "line 1", "exactly one"),
    "voltage": ("time,voltage,theta\n0,5,0\n", "line 1, column 'voltage'", "DC motor"),
    "no-channel": ("time,torque\n0,3e-4\n0.01,3e-4\n", "line 1", "no measured channel"),
    "no-time": ("torque,theta\n3e-4,0\n", "line 1", "no 'time' column"),
    "field-count": (f"{HEADER}\n0,3e-4,0\n", "line 2", "3 fields"),
    "bad-sigma": ("time,torque,theta,sigma_theta\n0,3e-4,0,0.01\n0.01,3e-4,0,0\n", "line 3, column 'sigma_theta'",
                  "not > 0"),
    "orphan-sigma": ("time,torque,theta,sigma_rod_position\n0,3e-4,0,0.01\n", "column 'sigma_rod_position'",
                     "no column 'rod_position'"),
    "run-split": ("run,time,torque,theta\na,0,3e-4,0\na,0.01,3e-4,0\nb,0,3e-4,0\nb,0.01,3e-4,0\na,0.02,3e-4,0\n",
                  "line 6, column 'run'", "continues after other runs"),
    "two-initial-states": ("time,torque,theta,initial_theta_dot\n0,3e-4,0,0.5\n0.01,3e-4,0,0.7\n",
                           "line 3, column 'initial_theta_dot'", "differs"),
    "bad-stroke": ("time,torque,theta,initial_stroke\n0,3e-4,0,0\n0.01,3e-4,0,\n", "column 'initial_stroke'",
                   "1 or -1"),
    "one-row": (f"{HEADER}\n0,3e-4,0,0\n", "line 2", "at least 2 rows"),
    "empty": ("# only a comment\n", "", "empty"),
    "no-rows": (f"{HEADER}\n", "", "no rows"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_get_one_line_errors(tmp_path, case):
    """Each malformed file raises MeasurementError (a ValueError), one line naming the file, line and column."""
    text, where, what = BAD_FILES[case]
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as excinfo:
        read_runs(path)
    message = str(excinfo.value)
    assert isinstance(excinfo.value, MeasurementError)
    assert message.startswith(str(path)) and where in message and what in message and "\n" not in message, message


def test_missing_file(tmp_path):
    with pytest.raises(MeasurementError, match="no such measurement file"):
        read_runs(tmp_path / "absent.csv")


def test_a_gap_can_be_accepted_with_max_step(tmp_path):
    """A long interval is refused by default and accepted with a larger max_step."""
    path = write(tmp_path, f"{HEADER}\n" + "\n".join(GOOD_ROWS) + "\n0.05,3e-4,0.1,0.01\n")
    with pytest.raises(MeasurementError, match="gap of 0.02 s"):
        read_runs(path, max_step=0.015)
    assert read_runs(path)[0].time.size == 5  # 0.02 s is within 3 times the median step 0.01 s
    assert read_runs(write(tmp_path, f"{HEADER}\n" + "\n".join(GOOD_ROWS) + "\n0.5,3e-4,0.1,0.01\n", "b.csv"),
                     max_step=0.5)[0].duration == 0.5


def test_python_runs_are_checked():
    """A Run built in Python is checked too, with the run's name in the message."""
    with pytest.raises(MeasurementError, match="run 'r'.*time must increase"):
        Run("r", [0.0, 0.02, 0.01], [0, 0, 0], {"theta": [0, 0, 0]})
    with pytest.raises(MeasurementError, match="unknown measured channel"):
        Run("r", [0.0, 0.01], [0, 0], {"alpha": [0, 0]})
    with pytest.raises(MeasurementError, match="3 values for 2 time stamps"):
        Run("r", [0.0, 0.01], [0, 0], {"theta": [0, 0, 0]})
    with pytest.raises(MeasurementError, match="measures no channel"):
        Run("r", [0.0, 0.01], [0, 0], {"theta": [math.nan, math.nan]})
    run = Run("r", [0.0, 0.01, 0.02, 0.03, 0.5], [0] * 5, {"theta": [0] * 5})
    with pytest.raises(MeasurementError, match="run 'r': a gap"):
        load_runs([run])
    with pytest.raises(MeasurementError, match="more than once"):
        load_runs([Run("r", [0.0, 0.01], [0, 0], {"theta": [0, 0]})] * 2)


def test_non_uniform_time_steps_are_zero_order_hold_steps_of_their_own_length():
    """Unequal steps between samples: the states at the samples match the independent reference solution.

    The samples are a random subset of a 5 ms grid (steps 5-70 ms) and the torque, which
    changes sign, is held from each sample to the next: the reference integrates the same
    held torque on the full grid (docs/model.md §1, §3).
    """
    rng = np.random.default_rng(10_000)
    fine = np.round(np.arange(801) * 0.005, 9)
    keep = np.sort(np.concatenate([[0, 800], rng.choice(np.arange(1, 800), 300, replace=False)]))
    times = fine[keep]
    torques = np.where(np.floor(times / 0.5) % 2 == 0, 0.35e-3, -0.2e-3)
    overrides = {"drag_coefficient": 0.96, "injection_line_height": 0.01}
    held = torques[np.searchsorted(times, fine[:-1], side="right") - 1]
    ref, _, _ = reference.simulate(held, dt=0.005, **overrides)
    ours = simulate(FluidRollParams(**overrides), times, torques)
    assert np.diff(times).max() > 0.05
    # measured differences: 4e-8 rad (θ), 1.3e-6 rad/s (γ̇), 2e-16 m (the rod moves in closed form)
    assert np.abs(ours[:, [0, 2]] - ref[keep][:, [0, 2]]).max() < 1e-5
    assert np.abs(ours[:, [1, 3]] - ref[keep][:, [1, 3]]).max() < 1e-5
    assert np.abs(ours[:, 4] - ref[keep][:, 4]).max() < 1e-12
