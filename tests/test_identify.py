"""System identification: recovering a perturbed robot's parameters from noisy runs, honest standard errors,
unidentifiable requests, the command line, and the fitted file driving train.py, evaluate.py and the paper study.

The measurements are made by the independent reference solution (tests/reference.py, scipy DOP853 at
rtol 1e-12), not by the simulator the fit uses, so a fit that recovers the truth has found the true
robot rather than its own numbers. Noise is seeded from 10 000 on (never the benchmark's seeds 0-99).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import reference
import yaml

from fluidroll_env import FluidRollParams, IntegratorSettings
from fluidroll_env.studies.identify import IdentificationError, Run, identify, read_runs, write_runs
from fluidroll_env.studies.identify import problem as problem_module
from fluidroll_env.studies.identify.cli import main as identify_main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import evaluate as evaluate_script  # noqa: E402

TRUTH = {"drag_coefficient": 0.96, "screw_efficiency": 0.864, "injection_line_height": 0.01, "rod_mass": 0.22}
"""The prototype: 20 % more drag, 10 % less screw efficiency, the injection port 1 cm up, a rod 10 % heavier."""
FITTED = list(TRUTH)
NOISE = {"theta": 0.005, "rod_position": 5e-5}  # rad, m
RATE = 100.0  # Hz
TIME = np.round(np.arange(401) / RATE, 9)  # 4 s
PROFILES = {
    "constant": np.full(TIME.size, 0.30e-3),
    "ramp": 0.15e-3 + 0.20e-3 * TIME / 4.0,
    "square": np.where(np.floor(TIME / 0.5) % 2 == 0, 0.35e-3, 0.20e-3),
}


def reference_run(torque: np.ndarray, x0=None, **overrides) -> dict:
    """θ and the rod position of the reference solution at the time stamps, under the held torques."""
    states, _, _ = reference.simulate(torque[:-1], dt=1.0 / RATE, x0=x0, **overrides)
    return {"theta": states[:, 0], "rod_position": states[:, 4]}


@pytest.fixture(scope="module")
def clean():
    """The prototype's noise-free θ and rod position in the three runs (reference solution)."""
    return {name: reference_run(torque, **TRUTH) for name, torque in PROFILES.items()}


def noisy_runs(clean: dict, seed: int, with_sigma: bool = True) -> list[Run]:
    rng = np.random.default_rng(seed)
    runs = []
    for name, torque in PROFILES.items():
        measured = {c: v + rng.normal(0.0, NOISE[c], v.size) for c, v in clean[name].items()}
        sigma = {c: np.full(TIME.size, NOISE[c]) for c in measured} if with_sigma else {}
        runs.append(Run(name, TIME, torque, measured, sigma))
    return runs


@pytest.fixture(scope="module")
def recovery(clean):
    """The four parameters fitted from Table I to the three noisy runs."""
    return identify(noisy_runs(clean, seed=10_000), FITTED)


def test_four_parameters_recovered_within_three_standard_errors(recovery):
    """From three noisy 4 s runs (θ and the rod position only), each of the four lies within 3 SE of the truth."""
    assert recovery.names == FITTED and recovery.success and not recovery.unidentifiable
    assert recovery.verdict is None
    # far above the data-identifiability tolerance 1e-4, which an exact degeneracy lies far below (< 1e-6)
    assert recovery.singular_values.min() > 1e-2
    for name, estimate, se in zip(recovery.names, recovery.estimate, recovery.standard_error):
        assert se is not None and 0 < se < 0.01 * abs(TRUTH[name])  # a real determination, not a loose one
        assert abs(estimate - TRUTH[name]) <= 3 * se, (name, estimate, se)
    assert recovery.params == FluidRollParams(**dict(zip(FITTED, recovery.estimate)))
    # The residuals are the noise: chi2 per sample about 1 for both channels (1203 samples each: ±0.12 at 3σ).
    for channel in NOISE:
        assert 0.85 < recovery.chi2[channel]["reduced"] < 1.15, recovery.chi2
    assert recovery.cost < 1e-5 * recovery.cost_start


def test_standard_errors_are_honest_over_noisy_repetitions(clean, recovery):
    """Over repetitions with fresh noise, (estimate − truth)ᵀ Cov⁻¹ (estimate − truth) follows χ² with 4 dof.

    The sum over 5 fits is χ²(20) if the covariance is honest: between 5.9 and 45.3 with
    probability 0.999 (a cheap version of benchmarks/identify_coverage.py, which measures the
    coverage of ±2 SE over 20 and more fits).
    """
    truth = np.array([TRUTH[n] for n in FITTED])
    total = 0.0
    for seed, result in [(10_000, recovery), *((s, None) for s in range(10_001, 10_005))]:
        result = result or identify(noisy_runs(clean, seed), FITTED)
        d = result.estimate - truth
        total += float(d @ np.linalg.solve(result.covariance, d))
    assert 5.9 < total < 45.3, total


def test_noise_levels_not_given_are_estimated(clean, recovery):
    """Without noise levels the fit estimates them from its residuals; the standard errors come out the same."""
    result = identify(noisy_runs(clean, seed=10_000, with_sigma=False), FITTED)
    for o in result.observations:
        assert o.sigma_source == "estimated"
        # 1203 samples per channel: the estimate's relative spread is 1/sqrt(2·1203) = 2 %
        assert o.sigma[0] == pytest.approx(NOISE[o.channel], rel=0.06)
    # the weights move by a few per cent: the estimates by far less than a standard error
    assert (np.abs(result.estimate - recovery.estimate) < 0.1 * np.array(recovery.standard_error)).all()
    assert np.allclose(result.standard_error, recovery.standard_error, rtol=0.1)


def test_parameters_the_rod_alone_cannot_separate_are_reported_unidentifiable(clean):
    """From the rod position alone, η and m_L enter only through k_rod = 2πη / (m_L ℓ (1 + μ_L)) (§3): the
    equations separate them (η also sets the pressure on the core), these data do not. The numerical rank
    test flags them; drag, which the rod does not feel, is flagged on its own; the product is still found."""
    runs = [Run(r.name, r.time, r.torque, {"rod_position": r.measured["rod_position"]},
                {"rod_position": r.sigma["rod_position"]}) for r in noisy_runs(clean, seed=10_000)]
    result = identify(runs, ["screw_efficiency", "rod_mass", "drag_coefficient"], starts=0)
    assert sorted(map(sorted, result.unidentifiable)) == [["drag_coefficient"], ["rod_mass", "screw_efficiency"]]
    assert result.standard_error == [None, None, None] and not result.reliable.any()
    assert result.correlation[0][1] is None
    assert any("rod_mass" in w and "screw_efficiency" in w and "cannot tell apart" in w for w in result.warnings)
    # the exact degeneracy lies orders of magnitude below the tolerance (the Jacobian is accurate)
    assert sorted(result.singular_values)[1] < 1e-6
    assert result.params.rod_acceleration_gain == pytest.approx(FluidRollParams(**TRUTH).rod_acceleration_gain,
                                                                rel=1e-3)


def test_unknown_initial_rate_is_fitted(clean):
    """A run that starts rolling at an unknown θ̇(0) = 0.5 rad/s: fitting θ̇(0) with drag recovers both."""
    x0 = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
    measured = reference_run(PROFILES["constant"], x0=x0, **TRUTH)
    rng = np.random.default_rng(10_010)
    run = Run("rolling", TIME, PROFILES["constant"], {c: v + rng.normal(0, NOISE[c], v.size) for c, v in
                                                       measured.items()}, {c: np.full(TIME.size, s) for c, s in
                                                                           NOISE.items()})
    start = FluidRollParams(**{**TRUTH, "drag_coefficient": 0.8})
    result = identify([run], ["drag_coefficient"], params=start, fit_initial=["theta_dot"])
    assert result.names == ["drag_coefficient", "initial_theta_dot[rolling]"]
    for value, estimate, se in zip((0.96, 0.5), result.estimate, result.standard_error):
        assert abs(estimate - value) <= 3 * se, (estimate, se)
    assert result.initial_states[0][1] == result.estimate[1]


def test_jacobian_is_one_batch_of_perturbed_robots(clean, monkeypatch):
    """Every column of the Jacobian (every run under every perturbed parameter set) is one simulator call."""
    calls = []
    original = problem_module.step_batch

    def counting(steps, torques, params, initial, integrator, last=None):
        calls.append(len(params))
        return original(steps, torques, params, initial, integrator, last)

    monkeypatch.setattr(problem_module, "step_batch", counting)
    runs = noisy_runs(clean, seed=10_000)
    fit = problem_module.FitProblem(runs, FluidRollParams(), FITTED, [], {}, IntegratorSettings())
    jac = fit.jacobian(fit.start / fit.scale)
    assert calls == [len(runs) * (2 * len(FITTED) + 1)]  # the base point and ± each parameter, for every run
    assert jac.shape == (fit.size, len(FITTED)) and np.isfinite(jac).all() and (np.abs(jac).sum(axis=0) > 0).all()


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"fit": ["core_mas"]}, "cannot fit 'core_mas'"),
        ({"fit": ["head_loss"]}, "cannot fit 'head_loss'"),
        ({"fit": "drag_coefficient"}, "must be a list of names"),
        ({"fit": ["drag_coefficient"], "fit_initial": ["stroke"]}, "cannot fit initial 'stroke'"),
        ({"fit": ["drag_coefficient"], "sigma": {"theta": -1.0}}, "sigma of theta"),
        ({"fit": ["drag_coefficient"], "sigma": {"alpha": 1.0}}, "unknown channel 'alpha'"),
        ({"fit": []}, "nothing to fit"),
    ],
    ids=["unknown", "switch", "string", "initial", "sigma", "channel", "empty"],
)
def test_bad_requests_get_one_line_errors(kwargs, expected):
    run = Run("r", TIME[:5], PROFILES["constant"][:5], {"theta": np.zeros(5)})
    with pytest.raises(IdentificationError) as excinfo:
        identify([run], **kwargs)
    assert expected in str(excinfo.value) and "\n" not in str(excinfo.value)


# -- the command line ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def measurement_files(clean, tmp_path_factory):
    """The three noisy runs as CSV files, and the command line's fit of them (report, parameter file, figures)."""
    folder = tmp_path_factory.mktemp("identify")
    paths = []
    for run in noisy_runs(clean, seed=10_000):
        path = folder / f"{run.name}.csv"
        write_runs(path, run)
        paths.append(str(path))
    out = folder / "fit"
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.run([sys.executable, "-m", "fluidroll_env.identify", *paths, "--fit", *FITTED, "--out", str(out),
                           "--no-progress"], cwd=folder, env=env, capture_output=True, text=True, timeout=300)
    return {"paths": paths, "out": out, "proc": proc}


def test_command_line_fits_and_writes_its_outputs(measurement_files, recovery):
    """python -m fluidroll_env.identify prints the estimates and the fit time, and writes every output file."""
    proc, out = measurement_files["proc"], measurement_files["out"]
    assert proc.returncode == 0, proc.stderr
    assert "fit time:" in proc.stdout and "drag_coefficient" in proc.stdout
    assert {p.name for p in out.iterdir()} == {"report.json", "params.json", "fit.png", "residuals.png"}
    report = json.loads((out / "report.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert report["schema"] == "fluidroll-identification/1"
    assert [f["name"] for f in report["fitted"]] == FITTED
    # The files' values are written exactly, so the command line's fit is the Python API's.
    assert [f["estimate"] for f in report["fitted"]] == pytest.approx(list(recovery.estimate), rel=1e-9)
    assert report["identifiability"]["identifiable"] is True and report["fit"]["seconds"] > 0
    fitted = FluidRollParams.from_file(out / "params.json")
    assert fitted == recovery.params.replace(**{f["name"]: f["estimate"] for f in report["fitted"]})


def test_command_line_reports_unidentifiable_requests(measurement_files, tmp_path, capsys):
    """Asking for the drag, which the rod position does not feel, from the rod position alone: exit status 3,
    the fit written, the parameter flagged in the table and the JSON."""
    rod_only = []
    for path in measurement_files["paths"]:
        run = read_runs(path)[0]
        rod_only.append(str(tmp_path / os.path.basename(path)))
        write_runs(rod_only[-1], Run(run.name, run.time, run.torque, {"rod_position": run.measured["rod_position"]},
                                     {"rod_position": run.sigma["rod_position"]}))
    status = identify_main([*rod_only, "--fit", "rod_mass", "drag_coefficient", "--out", str(tmp_path / "fit"),
                            "--no-plots", "--no-progress"])
    captured = capsys.readouterr()
    assert status == 3, captured.err
    assert "UNIDENTIFIABLE: drag_coefficient" in captured.out and "(unreliable)" in captured.out
    report = json.loads((tmp_path / "fit" / "report.json").read_text())
    assert report["identifiability"] == {**report["identifiability"], "identifiable": False,
                                         "unidentifiable": [["drag_coefficient"]]}
    flags = {f["name"]: (f["reliable"], f["standard_error"]) for f in report["fitted"]}
    assert flags["drag_coefficient"] == (False, None) and flags["rod_mass"][0] is True
    metadata = json.loads((tmp_path / "fit" / "params.json").read_text())["metadata"]["identified"]
    assert metadata["unidentifiable"] == [["drag_coefficient"]]


def test_command_line_bad_file_is_one_line_with_status_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,torque,theta\n0,3e-4,0\n0.01,3e-4,zero\n")
    assert identify_main([str(bad), "--fit", "drag_coefficient", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{bad}, line 3, column 'theta'" in err
    assert not (tmp_path / "o").exists()


# -- the fitted file drives the other tools ---------------------------------------------------------------


@pytest.fixture(scope="module")
def fitted_file(measurement_files):
    path = measurement_files["out"] / "params.json"
    assert measurement_files["proc"].returncode == 0
    return str(path)


def distance_at_constant_torque(params, seed: int, fraction: float = 0.27 / 0.4) -> float:
    """The distance rolled in one FluidRoll-v0 episode (reset with ``seed``) at a constant action."""
    env = gym.make("FluidRoll-v0", params=params)
    env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        _, reward, terminated, truncated, _ = env.step(np.array([fraction], dtype=np.float32))
        total += reward
        done = terminated or truncated
    env.close()
    return total


def test_fitted_file_drives_evaluate(fitted_file, tmp_path):
    """evaluate.py --params-file: the episodes run on the fitted robot (not Table I), recorded in results.json."""
    out = tmp_path / "results"
    assert evaluate_script.main(["--controllers", "const:0.27", "--episodes", "1", "--seed", "0", "--params-file",
                          fitted_file, "--out", str(out), "--no-plots", "--no-progress"]) == 0
    results = json.loads((out / "results.json").read_text())
    fitted = FluidRollParams.from_file(fitted_file)
    assert results["env_kwargs"]["params"] == fitted.to_dict()
    distance = results["controllers"][0]["summary"]["distance_m"]["mean"]
    assert distance == pytest.approx(distance_at_constant_torque(fitted, seed=0), rel=1e-12)
    assert abs(distance - distance_at_constant_torque(None, seed=0)) > 0.1  # Table I rolls elsewhere


def test_fitted_file_drives_the_paper_study(fitted_file, tmp_path, capsys):
    """The paper study with --params-file (and a --params override on top) runs on the fitted robot."""
    from fluidroll_env.studies.paper import main as paper_main

    out = tmp_path / "paper"
    assert paper_main(["--params-file", fitted_file, "--params", "pipe_port_height=0.02", "--torques", "0.3",
                       "--initial-rates", "0", "--scan-points", "2", "--tolerance", "0.05", "--no-figures",
                       "--no-progress", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    fitted = FluidRollParams.from_file(fitted_file)
    changed = results["model"]["params_changed"]
    assert changed == {**{n: getattr(fitted, n) for n in FITTED}, "pipe_port_height": 0.02}
    assert "drag_coefficient=" in capsys.readouterr().out


def test_fitted_file_drives_train_and_the_run_folders_benchmark(fitted_file, tmp_path):
    """train.py --params-file: the run records the fitted robot, and the benchmark that rebuilds the env from
    the run folder (args.yml) rolls the fitted robot."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "train.py"), "--algo", "ppo", "-n", "128", "--n-envs", "2",
         "--eval-freq", "0", "--benchmark-episodes", "1", "--no-progress", "--params-file", fitted_file,
         "-f", str(tmp_path), "--hyperparams", "n_steps:64", "batch_size:64", "n_epochs:1",
         "policy_kwargs:dict(net_arch=[8])"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run_dir = tmp_path / "ppo" / "FluidRoll-v0_1"
    args = yaml.safe_load((run_dir / "FluidRoll-v0" / "args.yml").read_text())
    fitted = FluidRollParams.from_file(fitted_file)
    assert args["params_file"] == fitted_file and args["env_kwargs"]["params"] == fitted.to_dict()
    bench = json.loads((run_dir / "benchmark" / "results.json").read_text())
    assert bench["env_kwargs"]["params"] == fitted.to_dict()
    const = next(c for c in bench["controllers"] if c["spec"] == "const:0.27")
    assert const["summary"]["distance_m"]["mean"] == pytest.approx(distance_at_constant_torque(fitted, 0), rel=1e-12)
    assert math.isfinite(next(c for c in bench["controllers"] if c["kind"] == "sb3")["summary"]["return"]["mean"])


# -- the worked example and the coverage benchmark run ----------------------------------------------------


def load_script(relative: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(relative.replace("/", "_")[:-3], os.path.join(ROOT, relative))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_worked_example_runs_and_recovers_its_prototype(tmp_path, capsys):
    """examples/identify_synthetic.py writes the CSV files, fits, and prints estimates within 3 SE of the truth."""
    example = load_script("examples/identify_synthetic.py")
    assert example.main(["--out", str(tmp_path), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert {p.name for p in tmp_path.iterdir()} == {"run_constant.csv", "run_ramp.csv", "run_square.csv", "fit"}
    z = [float(line.split()[-1]) for line in out.splitlines() if line.split()[:1] and line.split()[0] in FITTED
         and line.split()[-1][0] in "+-"]
    assert len(z) == 4 and all(abs(v) <= 3 for v in z), out
    assert FluidRollParams.from_file(tmp_path / "fit" / "params.json").drag_coefficient == pytest.approx(0.96, rel=1e-3)
