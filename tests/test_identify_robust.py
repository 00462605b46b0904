"""Identification on hard data: accurate Jacobians on rich excitation, every structural combination refused,
fits that do not describe the data flagged, unit mistakes named, and coverage over random robots.

Measurements here come from the package's simulator (`simulate`) with seeded noise (seeds from 30 000 on,
never the benchmark's 0-99); what is checked against them is independent of the fit: the true parameters,
a Jacobian taken with a hundred times smaller steps, the structure of the equations in docs/model.md.
"""

from __future__ import annotations

import importlib.util
import math
import os

import numpy as np
import pytest

from fluidroll_env import FluidRollParams, IntegratorSettings
from fluidroll_env.studies.identify import Run, identify, read_runs, simulate, write_runs
from fluidroll_env.studies.identify import problem as problem_module
from fluidroll_env.studies.identify.cli import main as identify_main
from fluidroll_env.studies.identify.convergence import divergence, next_horizon
from fluidroll_env.studies.identify.fit import StructurallyUnidentifiable
from fluidroll_env.studies.identify.structure import STRUCTURAL_TOLERANCE, structural_singular_values

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRUTH = FluidRollParams(drag_coefficient=1.056, screw_efficiency=0.8, injection_line_height=0.01, rod_mass=0.22,
                        rod_friction=0.3)
"""A robot whose rod is fast (less friction): many stroke reversals, where the old step was percents off."""
TIME = np.round(np.arange(401) / 100.0, 9)  # 4 s at 100 Hz
RICH = {  # torques that switch sign and sweep frequencies (N·m), within the motor's 0.4 mN·m
    "chirp": 0.35e-3 * np.sin(2 * np.pi * (0.2 * TIME + 0.3 * TIME ** 2)),
    "switch": np.where(np.floor(TIME / 0.7) % 2 == 0, 0.35e-3, -0.3e-3),
    "ramp": -0.3e-3 + 0.6e-3 * TIME / 4.0,
}
NOISE = {"theta": 0.005, "rod_position": 5e-5, "gamma_dot": 0.05}


def rich_runs(truth: FluidRollParams = TRUTH, seed: int = 30_000, time=TIME, profiles=RICH) -> list[Run]:
    """Three runs of ``truth`` under the rich profiles, three channels measured with their noise levels given."""
    rng = np.random.default_rng(seed)
    runs = []
    for name, torque in profiles.items():
        s = simulate(truth, time, torque)
        clean = {"theta": s[:, 0], "rod_position": s[:, 4], "gamma_dot": s[:, 3]}
        runs.append(Run(name, time, torque, {c: v + rng.normal(0, NOISE[c], v.size) for c, v in clean.items()},
                        {c: np.full(time.size, NOISE[c]) for c in clean}))
    return runs


FIT = ["drag_coefficient", "screw_efficiency", "injection_line_height", "rod_mass"]


def test_jacobian_agrees_with_a_hundred_times_smaller_step_on_rich_excitation(monkeypatch):
    """At the truth, on sign switches and a chirp, the Jacobian's columns match those of steps 100 times smaller
    to 1e-4; the old fixed step of 1e-4 was percents off (the standard errors came out 0.6 times too small)."""
    problem = problem_module.FitProblem(rich_runs(), TRUTH, FIT, [], {}, IntegratorSettings())
    u = problem.start / problem.scale
    problem.jacobian(u)  # sets each column's step from its own sensitivity
    steps = problem.difference_steps(u)
    jac = problem.jacobian(u)

    def with_steps(h_max, fraction):
        monkeypatch.setattr(problem_module, "DIFFERENCE_STEP", h_max)
        monkeypatch.setattr(problem_module, "SENSITIVITY_FRACTION", fraction)
        return problem.jacobian(u)

    fine = with_steps(float(np.min(steps)) / 100.0, 1e-30)
    error = np.linalg.norm(jac - fine, axis=0) / np.linalg.norm(fine, axis=0)
    assert (error < 1e-4).all(), error
    coarse = with_steps(1e-4, 1e30)
    error_coarse = np.linalg.norm(coarse - fine, axis=0) / np.linalg.norm(fine, axis=0)
    assert error_coarse.max() > 1e-2, error_coarse  # the check can fail: the old step fails it

    def se(j):
        return np.sqrt(np.diag(np.linalg.inv(j.T @ j)))

    assert se(jac) == pytest.approx(se(fine), rel=1e-3)
    assert (se(coarse) / se(fine)).min() < 0.8  # what the old step reported


def test_rich_excitation_fit_recovers_the_robot_with_honest_errors():
    """Sign switches, a chirp and a ramp through zero, three channels: each of four parameters within 3 SE, χ² 1."""
    result = identify(rich_runs(), FIT, params={"rod_friction": 0.3})  # the fit starts from Table I otherwise
    assert result.verdict is None and not result.unidentifiable
    for name, estimate, se in zip(result.names, result.estimate, result.standard_error):
        assert se is not None and abs(estimate - getattr(TRUTH, name)) <= 3 * se, (name, estimate, se)
    assert 0.9 < 2 * result.cost / result.dof < 1.1


STRUCTURAL = [
    (("body_mass", "body_inertia"), "M_b R² + I_b"),
    (("rod_mass", "rod_friction"), "m_L (1 + μ_L)"),
    (("screw_efficiency", "screw_lead"), "η / ℓ"),
    (("injection_line_height", "pipe_port_height"), "Z_il − Z_p (1 − cos γ_il)"),
    (("pipe_port_height", "injection_port_angle"), "Z_il − Z_p (1 − cos γ_il)"),
    (("injection_line_height", "injection_port_angle"), "Z_il − Z_p (1 − cos γ_il)"),
    (("drag_coefficient", "bend_loss_coefficient"), "K_b D_c h + C_D ρ_f A_c"),
]


@pytest.fixture(scope="module")
def small_file(tmp_path_factory):
    """A short measurement file (rest start, constant torque): the refusals come before any simulation."""
    path = tmp_path_factory.mktemp("structural") / "run.csv"
    write_runs(path, Run("r", TIME[:50], np.full(50, 3e-4), {"theta": np.zeros(50)}))
    return str(path)


@pytest.mark.parametrize(("pair", "combination"), STRUCTURAL, ids=lambda v: "-".join(v) if isinstance(v, tuple)
                         else None)
def test_structural_pair_is_refused_with_status_3_and_its_combination(small_file, tmp_path, capsys, pair,
                                                                      combination):
    """Every exact combination of docs/identify.md: exit 3 before any fit, the combination named, nothing written.

    Z_p and γ_il are tested at Z_p = 2 cm, where the angle does enter (at Table I's Z_p = 0 it does not at all)."""
    extra = ["--params", "pipe_port_height=0.02"] if "injection_port_angle" in pair else []
    status = identify_main([small_file, "--fit", *pair, *extra, "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 3, err
    assert combination in err and all(name in err for name in pair) and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_structural_refusal_in_python_names_the_groups(small_file):
    """The Python API raises before any simulation, with each group (here two) and the head-loss form's variant."""
    with pytest.raises(StructurallyUnidentifiable) as excinfo:
        identify([small_file], ["rod_mass", "screw_lead", "rod_friction", "screw_efficiency", "drag_coefficient"])
    assert sorted(sorted(g.names) for g in excinfo.value.groups) == [["rod_friction", "rod_mass"],
                                                             ["screw_efficiency", "screw_lead"]]
    with pytest.raises(StructurallyUnidentifiable, match="force"):
        identify([small_file], ["drag_coefficient", "bend_loss_coefficient"], params={"head_loss": "force"})


def test_structural_tolerance_separates_exact_combinations_from_separable_pairs():
    """Exact combinations lie below 1e-8, pairs the equations separate (even strongly correlated ones) above
    1e-3: the tolerance sits orders of magnitude from both."""
    p = FluidRollParams(pipe_port_height=0.02)
    for pair, _ in STRUCTURAL:
        assert structural_singular_values(p, pair)[0].min() < 1e-8, pair
    for pair in [("screw_efficiency", "rod_mass"), ("body_mass", "core_mass"), ("body_inertia", "body_radius"),
                 ("drag_coefficient", "expansion_loss_coefficient"), tuple(FIT), ("pipe_length", "fluid_viscosity")]:
        assert structural_singular_values(p, pair)[0].min() > 1e-3, pair
    assert 1e-8 < STRUCTURAL_TOLERANCE < 1e-3


def test_a_fit_that_does_not_describe_the_data_exits_4_naming_run_and_time(tmp_path, capsys):
    """A robot with a 60 % heavier carrier, fitted for the drag only: χ²/dof far above 1, exit 4, and the run and
    time where the model stops following the data; the outputs are still written."""
    wrong = TRUTH.replace(body_inertia=0.0224)
    paths = []
    for run in rich_runs(wrong, seed=30_001):
        paths.append(str(tmp_path / f"{run.name}.csv"))
        write_runs(paths[-1], run)
    status = identify_main([*paths, "--fit", "drag_coefficient", "--params",
                            *(f"{n}={getattr(TRUTH, n)}" for n in [*FIT[1:], "rod_friction"]), "--starts", "1",
                            "--out", str(tmp_path / "fit"), "--no-plots", "--no-progress"])
    err = capsys.readouterr().err
    assert status == 4, err
    assert "bad fit" in err and "chi2/dof" in err and "stops following the data on run" in err and "t = " in err
    assert (tmp_path / "fit" / "report.json").exists()


def test_estimated_noise_cannot_hide_a_bad_fit():
    """With the noise levels estimated, χ² is 1 by construction: the residuals' structure flags the bad fit."""
    runs = [Run(r.name, r.time, r.torque, r.measured) for r in rich_runs(TRUTH.replace(body_inertia=0.0224), 30_002)]
    result = identify(runs, ["drag_coefficient"], params=TRUTH, starts=0)
    assert result.verdict is not None and "not white" in result.verdict


def test_horizons_never_jump_past_where_the_fit_follows_the_data():
    """The next horizon reaches at most to where every run is still followed (at least 25 % further than the
    current one, at most twice as far), and the whole runs once all of them are followed to the end."""
    assert next_horizon(0.5, [1.7, None, 0.9], 4.0) == pytest.approx(0.9)
    assert next_horizon(0.5, [0.3, None], 4.0) == pytest.approx(0.625)
    assert next_horizon(0.5, [None, 3.0], 4.0) == pytest.approx(1.0)
    assert next_horizon(2.5, [None, None], 4.0) is None
    problem = problem_module.FitProblem(rich_runs(), TRUTH, ["drag_coefficient"], [], {}, IntegratorSettings())
    u = problem.start / problem.scale
    assert divergence(problem, problem.residuals(u)) == [None, None, None]  # the truth follows its data
    wrong = problem.start.copy() / problem.scale * 1.5
    times = divergence(problem, problem.residuals(wrong))
    assert all(t is not None and 0.0 <= t < 4.0 for t in times)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda rows: [(t, 1e3 * q, th) for t, q, th in rows], "look like mN·m: name the column torque_mNm"),
        (lambda rows: [(1e3 * t, q, th) for t, q, th in rows], "look like milliseconds"),
    ],
    ids=["torque-in-mNm", "time-in-ms"],
)
def test_certain_unit_mistakes_are_refused_before_the_fit(tmp_path, capsys, edit, expected):
    rows = [(float(t), 3e-4, 0.0) for t in TIME[:100]]
    path = tmp_path / "run.csv"
    path.write_text("time,torque,theta\n" + "".join(f"{t!r},{q!r},{th!r}\n" for t, q, th in edit(rows)))
    assert identify_main([str(path), "--fit", "drag_coefficient", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1 and not (tmp_path / "o").exists()


def test_rod_position_in_millimetres_is_refused(tmp_path):
    run = Run("mm", TIME[:100], np.full(100, 3e-4), {"rod_position": np.linspace(0.0, 15.0, 100)})
    with pytest.raises(ValueError, match="millimetres"):
        identify([run], ["rod_mass"])


def test_theta_in_degrees_gets_a_warning_naming_it():
    runs = rich_runs()[2:]  # the ramp
    run = Run("deg", runs[0].time, runs[0].torque, {"theta": np.degrees(runs[0].measured["theta"])})
    result = identify([run], ["drag_coefficient"], starts=0, sigma={"theta": 0.3})
    assert any("theta" in w and "degrees instead of radians" in w for w in result.warnings), result.warnings
    assert result.verdict is not None  # and the fit itself is flagged


def test_messages_print_plain_numbers_and_a_byte_order_mark_is_accepted(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,torque,theta\n0,3e-4,0\n0.57,3e-4,0\n0.57,3e-4,0\n")
    with pytest.raises(ValueError) as excinfo:
        read_runs(bad)
    assert "0.57 does not increase" in str(excinfo.value) and "np." not in str(excinfo.value)
    bom = tmp_path / "bom.csv"
    bom.write_bytes("\ufefftime,torque,theta\n0,3e-4,0\n0.01,3e-4,0.001\n".encode())
    (run,) = read_runs(bom)
    assert run.time.tolist() == [0.0, 0.01] and run.measured["theta"][1] == 0.001


def _benchmark():
    spec = importlib.util.spec_from_file_location("identify_coverage", os.path.join(ROOT, "benchmarks",
                                                                                  "identify_coverage.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_coverage_over_random_robots_and_excitations():
    """The coverage benchmark's first cases (random robots, sign switches, chirps, ramps, random channels and
    noise levels): the truth within 2 SE in at least 85 % of the pairs, and no unflagged fit with χ²/dof > 1.5.

    With honest errors about 95 % lie within 2 SE; the errors of the old fixed step (0.6 times too small) put
    about 78 % there, which fails this check."""
    bench = _benchmark()
    records = [bench.run_case(i) for i in range(8)]
    summary = bench.summarize(records)
    assert summary["unflagged_chi2_above_1.5"] == 0
    assert summary["pairs"] >= 12 and summary["within_2"] >= 0.85, summary
    assert math.isfinite(summary["within_1"])


def test_residual_driven_horizons_escape_the_false_valley_of_a_whole_run_fit():
    """The coverage benchmark's case 45 (θ alone, noisy, 50 Hz; core mass, port height and rod friction moved):
    fitted whole at once it ends in a false valley, flagged; grown by its residuals it recovers the robot."""
    bench = _benchmark()
    case = bench.draw_case(45)
    whole = identify(case["runs"], case["names"], horizons=(), starts=0, max_nfev=60)
    assert whole.verdict is not None and "stops following the data" in whole.verdict
    grown = identify(case["runs"], case["names"], starts=0)
    assert grown.verdict is None and 2 * grown.cost / grown.dof < 1.5
    for name, estimate, se in zip(grown.names, grown.estimate, grown.standard_error):
        assert se is not None and abs(estimate - case["truth"][name]) <= 3 * se, (name, estimate, se)


def test_further_starts_alternate_a_shorter_opening_with_spread_points():
    """The further starts: the first point with the first horizon 1/16, a spread point with 1/8, the first point
    with 1/32; spread points lie inside the bounds and differ from the first."""
    from fluidroll_env.studies.identify.solve import AUTO_FIRST_HORIZON, starting_points

    problem = problem_module.FitProblem(rich_runs(), TRUTH, FIT, [], {}, IntegratorSettings())
    u0 = problem.start / problem.scale
    starts = starting_points(problem, u0, 3)
    assert [first for _, first in starts] == [AUTO_FIRST_HORIZON / 2, AUTO_FIRST_HORIZON, AUTO_FIRST_HORIZON / 4]
    assert (starts[0][0] == u0).all() and (starts[2][0] == u0).all()
    spread = starts[1][0]
    assert not np.allclose(spread, u0) and (spread > problem.lower).all() and (spread < problem.upper).all()
