"""The paper-reproduction study: its results, its claims and its command line, on reduced case sets."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from fluidroll_env import FluidRollParams
from fluidroll_env.studies.paper import (
    FIGURE_FILES,
    find_critical_torque,
    first_top_pass_time,
    main,
    parse_params,
    run_constant_torque,
    run_study,
)

TORQUES = (0.24, 0.25, 0.3, 0.4)  # mN·m: both sides of the critical torque and the north-pole case
RATES = (-math.pi, -math.pi / 2, math.pi / 2, math.pi)  # rad/s: negative and positive θ̇(0)
SCAN_POINTS = 21


@pytest.fixture(scope="module")
def results():
    return run_study(torques=TORQUES, initial_rates=RATES, scan_points=SCAN_POINTS)


def claims_by_id(res: dict) -> dict:
    return {c["id"]: c for c in res["claims"]}


def test_results_are_strict_json(results):
    text = json.dumps(results, allow_nan=False)
    assert json.loads(text)["critical_torque_mNm"] == results["critical_torque_mNm"]


def test_critical_torque_lies_between_the_papers_neighbouring_torques(results):
    crit = results["critical_torque"]
    assert 0.24 < crit["value_mNm"] < 0.25
    assert crit["circulating_mNm"] - crit["value_mNm"] <= 1e-4 + 1e-12
    patterns = {r["torque_mNm"]: r["pattern"] for r in results["case1"]["runs"]}
    assert patterns == {0.24: "swing", 0.25: "circulation", 0.3: "circulation", 0.4: "circulation"}


def test_distance_falls_with_torque_past_the_critical_torque(results):
    crit = results["critical_torque_mNm"]
    above = [r["distance_m"] for r in results["case1"]["runs"] if r["torque_mNm"] > crit]
    assert len(above) == 3
    assert all(b < a for a, b in zip(above, above[1:]))
    below = [r["distance_m"] for r in results["case1"]["runs"] if r["torque_mNm"] <= crit]
    assert min(below) > max(above)
    assert claims_by_id(results)["case1_distance_falls"]["status"] == "reproduced"


def test_case1_claims(results):
    claims = claims_by_id(results)
    assert claims["case1_main_direction"]["status"] == "reproduced"
    assert claims["case1_critical_torque"]["status"] == "reproduced"
    pole = claims["case1_north_pole_early"]
    assert 0.0 < pole["measured"]["first_top_pass_s"] < 1.0
    assert pole["status"] in ("reproduced", "partly reproduced")


def test_case2_claims_match_the_model_specification(results):
    claims = claims_by_id(results)
    assert claims["case2_main_direction"]["status"] == "reproduced"
    assert claims["case2_distance_with_initial_rate"]["status"] == "reproduced"
    assert claims["case2_negative_rate_boosts_core"]["status"] == "reproduced"
    last = claims["case2_positive_rate_keeps_core_low"]
    assert last["status"] == "not reproduced" and last["reproduced"] is False
    assert last["measured"]["trend_reproduced"] is True
    assert last["note"]  # says honestly what does and does not hold


def test_every_claim_is_measured(results):
    for claim in results["claims"]:
        assert claim["paper"] and claim["ours"] and claim["measured"]
        assert claim["status"] in ("reproduced", "partly reproduced", "not reproduced", "not tested")


def test_first_top_pass_is_interpolated_within_the_step():
    fine = first_top_pass_time(run_constant_torque(0.4, dt=0.002))
    coarse = first_top_pass_time(run_constant_torque(0.4, dt=0.02))
    assert abs(fine - coarse) < 1e-3
    assert first_top_pass_time(run_constant_torque(0.2)) is None


def test_critical_torque_moves_with_the_core_mass():
    light = find_critical_torque(FluidRollParams(core_mass=0.2))
    heavy = find_critical_torque({"core_mass": 0.3})
    assert light.value_mNm < 0.24 < 0.25 < heavy.value_mNm


def test_parse_params_reads_numbers_and_strings():
    p = parse_params(["core_mass=0.3", "pipe_reynolds_speed=pump"])
    assert p.core_mass == 0.3 and p.pipe_reynolds_speed == "pump"


def test_unknown_parameter_exits_2_listing_the_fields(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["--out", str(tmp_path), "--params", "core_mas=0.3"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "core_mas" in err and "core_mass" in err and "pipe_reynolds_speed" in err
    assert not os.listdir(tmp_path)


def test_control_step_must_divide_the_run(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["--out", str(tmp_path), "--dt", "0.03"])
    assert exc.value.code == 2
    assert "divide" in capsys.readouterr().err


def test_command_line_writes_every_file(tmp_path):
    out = tmp_path / "figures"
    cmd = [sys.executable, "-m", "fluidroll_env.studies.paper", "--out", str(out), "--no-progress",
           "--torques", "0.24", "0.3", "--initial-rates", str(-math.pi), str(math.pi), "--scan-points", "11"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    names = sorted(os.listdir(out))
    assert names == sorted([*FIGURE_FILES, "results.json", "claims.md"])  # no temporary files left behind
    for name in FIGURE_FILES:
        with open(out / name, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    res = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert 0.24 < res["critical_torque_mNm"] < 0.25
    assert [r["torque_mNm"] for r in res["case1"]["runs"]] == [0.24, 0.3]
    assert np.allclose([r["initial_rate_rad_s"] for r in res["case2"]["runs"]], [-math.pi, math.pi])
    assert len(res["scan"]["torque_mNm"]) == 11
    assert sorted(res["files"]) == names
    assert "critical torque" in proc.stdout
    assert (out / "claims.md").read_text(encoding="utf-8").startswith("| case |")
