"""The paper's claims, each measured on the study's runs, with whether this model reproduces it."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from ...physics.params import FluidRollParams
from .cases import (
    EARLY_TIME,
    PAPER_CRITICAL_TORQUE_MNM,
    PAPER_EXP_INITIAL_MNM,
    PAPER_EXP_TAU,
    PAPER_NEXT_TORQUE_MNM,
    PAPER_POLE_TIME,
    PAPER_POLE_TORQUE_MNM,
    POLE_TIME_TOLERANCE,
    STATUSES,
    Run,
    StudyRuns,
    rate_label,
)

__all__ = ["study_results", "claims_markdown"]

# -- the paper's claims, measured ----------------------------------------------------------------


def _claim(cid: str, case: int, paper: str, ours: str, status: str, measured: dict, note: str = "") -> dict:
    assert status in STATUSES
    return {"id": cid, "case": case, "paper": paper, "ours": ours, "status": status,
            "reproduced": status == "reproduced", "measured": measured, "note": note}


def _fmt(values: Iterable[float], digits: int = 3) -> str:
    return ", ".join(f"{v:.{digits}g}" for v in values)


def _ripple_start(distances: Sequence[float], torques: Sequence[float]) -> float:
    """The first torque (mN·m) after which the distance rises again (the start of the ripples)."""
    for i in range(1, len(distances)):
        if distances[i] > distances[i - 1]:
            return float(torques[i - 1])
    return float(torques[-1])


def _claims(runs: StudyRuns) -> list[dict]:
    """Each claim of the paper's Section V, with our measured figures and whether they agree."""
    c1 = [r.summary for r in runs.case1]
    t1 = [r.torque_mNm for r in runs.case1]
    crit = runs.critical.value_mNm
    dur = f"{runs.duration:g} s"
    claims = []

    # Case 1, claim 1: the carrier rolls forward while the core turns the other way.
    thetas = [s["theta_rad"] for s in c1]
    gammas = [s["gamma_rad"] for s in c1]
    ok = all(th > 0 for th in thetas) and all(g < 0 for g in gammas)
    claims.append(_claim(
        "case1_main_direction", 1,
        "The sphere rolls in the main direction (clockwise) by the core's counter-clockwise rotation.",
        f"θ({dur}) = {_fmt(thetas)} rad (> 0) and γ({dur}) = {_fmt(gammas)} rad (< 0) "
        f"for T_m = {_fmt(t1)} mN·m" if ok else
        f"θ({dur}) = {_fmt(thetas)} rad, γ({dur}) = {_fmt(gammas)} rad for T_m = {_fmt(t1)} mN·m: "
        "not every run rolls forward with the core turning backwards",
        "reproduced" if ok else "not reproduced",
        {"torque_mNm": t1, "theta_rad": thetas, "gamma_rad": gammas},
    ))

    # Case 1, claim 2: swing below the critical torque, circulation above; the paper's 0.24 mN·m.
    patterns = [s["pattern"] for s in c1]
    if crit is None:
        consistent, in_paper_gap = False, False
    else:
        consistent = all((p == "swing") == (t <= crit) for t, p in zip(t1, patterns))
        in_paper_gap = PAPER_CRITICAL_TORQUE_MNM <= crit < PAPER_NEXT_TORQUE_MNM
    scan_consistent = crit is not None and all(
        (s["pattern"] == "swing") == (t <= crit) for t, s in zip(runs.scan_torques, runs.scan_runs))
    status = "reproduced" if consistent and in_paper_gap else (
        "partly reproduced" if consistent and crit is not None else "not reproduced")
    crit_text = "none found in the bracket" if crit is None else f"{crit:.5f} mN·m"
    claims.append(_claim(
        "case1_critical_torque", 1,
        f"The core swings in the lower hemisphere up to a critical torque of {PAPER_CRITICAL_TORQUE_MNM} mN·m and "
        "circulates round the whole pipe above it.",
        f"critical torque {crit_text} (bisection); "
        + "; ".join(f"{t:g}: {p}" for t, p in zip(t1, patterns)),
        status,
        {"critical_torque_mNm": crit, "torque_mNm": t1, "pattern": patterns,
         "runs_consistent_with_critical": consistent, "scan_consistent_with_critical": scan_consistent,
         "between_paper_0_24_and_0_25": in_paper_gap},
        (f"The paper's torques step from {PAPER_CRITICAL_TORQUE_MNM} to {PAPER_NEXT_TORQUE_MNM} mN·m; its core "
         f"swings at the first and circulates at the second, and so does ours, with the boundary at {crit:.5f} "
         "mN·m in between (errata E4, E5 of the model)." if status == "reproduced" else
         "Both patterns appear, but the boundary is not between the paper's 0.24 and 0.25 mN·m."
         if status == "partly reproduced" else ""),
    ))

    # Case 1, claim 3: past the critical torque the distance falls as the torque rises.
    above = [(t, s["distance_m"]) for t, s in zip(t1, c1) if crit is not None and t > crit]
    runs_falling = all(b[1] < a[1] for a, b in zip(above, above[1:]))
    scan = list(zip(runs.scan_torques.tolist(), [s["distance_m"] for s in runs.scan_runs]))
    below_scan = [d for t, d in scan if crit is not None and t <= crit]
    above_scan = [d for t, d in scan if crit is not None and t > crit]
    climb = 0.0  # the most the scan's distance past the critical torque climbs back after a dip (m)
    lowest = math.inf
    for d in above_scan:
        lowest = min(lowest, d)
        climb = max(climb, d - lowest)
    measured = {
        "torque_mNm": [a[0] for a in above], "distance_m": [a[1] for a in above],
        "runs_strictly_falling": runs_falling,
        "scan_distance_just_below_critical_m": below_scan[-1] if below_scan else None,
        "scan_distance_just_above_critical_m": above_scan[0] if above_scan else None,
        "scan_max_distance_above_critical_m": max(above_scan) if above_scan else None,
        "scan_max_distance_below_critical_m": max(below_scan) if below_scan else None,
        "scan_largest_climb_above_critical_m": climb,
    }
    tested = len(above) >= 2 or (below_scan and above_scan)
    jump = bool(below_scan and above_scan and max(above_scan) < below_scan[-1])
    ok = runs_falling and jump
    ours = (f"distance at {dur}: " + ("; ".join(f"{t:g} mN·m: {d:.3f} m" for t, d in above)
                                    or "no case-1 torque above the critical torque")
            + (f"; the scan drops from {below_scan[-1]:.3f} m to {above_scan[0]:.3f} m across the critical "
               f"torque and never climbs back above {max(above_scan):.3f} m" if below_scan and above_scan else ""))
    claims.append(_claim(
        "case1_distance_falls", 1,
        "The displacement converges to lower values as the torque rises past the critical torque: more torque "
        "does not roll the carrier farther.",
        ours,
        ("reproduced" if ok else "not reproduced") if tested else "not tested",
        measured,
        (f"Past about {_ripple_start(above_scan, runs.scan_torques[-len(above_scan):]):.2f} mN·m the fine scan "
         f"levels off and ripples, climbing back by up to {climb:.3f} m as the number of passes steps up; "
         "at the paper's torques the fall is steady." if ok and climb > 0 else ""),
    ))

    # Case 1, claim 4: at 0.4 mN·m the core passes the north pole early (about 0.6 s).
    pole = runs.pole_run.summary
    tp = pole["first_top_pass_s"]
    if tp is None:
        status, ours = "not reproduced", f"at {PAPER_POLE_TORQUE_MNM} mN·m the core never passes the top"
    else:
        status = ("reproduced" if abs(tp - PAPER_POLE_TIME) <= POLE_TIME_TOLERANCE else
                  "partly reproduced" if tp < EARLY_TIME else "not reproduced")
        ours = f"first pass over the top at {tp:.2f} s ({pole['circulations']} passes in {dur})"
    claims.append(_claim(
        "case1_north_pole_early", 1,
        f"With T_m = {PAPER_POLE_TORQUE_MNM} mN·m the core passes the north pole at approx. {PAPER_POLE_TIME} s.",
        ours, status,
        {"torque_mNm": PAPER_POLE_TORQUE_MNM, "first_top_pass_s": tp, "paper_s": PAPER_POLE_TIME,
         "circulations": pole["circulations"]},
        (f"Early, as the paper says, but {abs(tp - PAPER_POLE_TIME):.2f} s "
         f"{'earlier' if tp < PAPER_POLE_TIME else 'later'} than its {PAPER_POLE_TIME} s, which is read off its "
         "Fig. 5." if status == "partly reproduced" else ""),
    ))

    # Case 2.
    c2 = [r.summary for r in runs.case2]
    rates = [r.initial_rate for r in runs.case2]
    rl = [rate_label(v) for v in rates]

    # Case 2, claim 1: the carrier always ends up moving in the main direction.
    thd = [s["theta_dot_rad_s"] for s in c2]
    th = [s["theta_rad"] for s in c2]
    ok = all(v > 0 for v in thd) and all(v > 0 for v in th)
    claims.append(_claim(
        "case2_main_direction", 2,
        "Whatever its initial velocity, the core carries the sphere in the main direction.",
        f"at {dur}: θ̇ = {_fmt(thd)} rad/s and θ = {_fmt(th)} rad for θ̇(0) = {', '.join(rl)} rad/s",
        "reproduced" if ok else "not reproduced",
        {"initial_rate_rad_s": rates, "theta_dot_rad_s": thd, "theta_rad": th},
    ))

    # Case 2, claim 2: less distance as θ̇(0) goes from π to −π.
    dist = [s["distance_m"] for s in c2]
    ok = all(b > a for a, b in zip(dist, dist[1:]))
    claims.append(_claim(
        "case2_distance_with_initial_rate", 2,
        "The carrier reaches shorter distances as the initial velocity θ̇(0) changes from π to −π.",
        f"distance at {dur}: " + "; ".join(f"{r}: {d:.3f} m" for r, d in zip(rl, dist)),
        ("reproduced" if ok else "not reproduced") if len(dist) >= 2 else "not tested",
        {"initial_rate_rad_s": rates, "distance_m": dist, "strictly_increasing_with_rate": ok},
    ))

    # Case 2, claim 3: negative θ̇(0) boosts the core over the north pole.
    circ = [s["circulations"] for s in c2]
    neg = [c for v, c in zip(rates, circ) if v < 0]
    pos = [c for v, c in zip(rates, circ) if v > 0]
    tested = bool(neg and pos)
    ok = tested and min(neg) > max(pos)
    claims.append(_claim(
        "case2_negative_rate_boosts_core", 2,
        "Negative initial velocities boost the core over the north pole.",
        "passes over the top: " + "; ".join(f"{r}: {c}" for r, c in zip(rl, circ)),
        ("reproduced" if ok else "not reproduced") if tested else "not tested",
        {"initial_rate_rad_s": rates, "circulations": circ,
         "fewest_passes_negative_rate": min(neg) if neg else None,
         "most_passes_positive_rate": max(pos) if pos else None},
    ))

    # Case 2, claim 4: positive θ̇(0) keeps the core in the lower hemisphere up to the farthest point.
    before = [s["passes_before_farthest"] for s in c2]
    upper = [s["upper_hemisphere_at_farthest"] for s in c2]
    pos_before = [b for v, b in zip(rates, before) if v > 0]
    trend = len(circ) >= 2 and all(b <= a for a, b in zip(circ, circ[1:])) and circ[0] > circ[-1]
    tested = bool(pos_before)
    ok = tested and all(b == 0 for b in pos_before)
    claims.append(_claim(
        "case2_positive_rate_keeps_core_low", 2,
        "Positive initial velocities keep the core in the lower hemisphere when the sphere reaches its maximal "
        "distance.",
        "passes over the top before the farthest point: "
        + "; ".join(f"{r}: {b}" for r, b in zip(rl, before))
        + (" — the trend holds (fewer passes as θ̇(0) grows) but the core still passes the top"
           if trend and not ok else ""),
        ("reproduced" if ok else "not reproduced") if tested else "not tested",
        {"initial_rate_rad_s": rates, "passes_before_farthest": before, "circulations": circ,
         "upper_hemisphere_at_farthest": upper, "farthest_time_s": [s["farthest_time_s"] for s in c2],
         "trend_reproduced": trend},
        "Not reproduced: with positive θ̇(0) our core still goes over the top a few times; only the trend, fewer "
        "passes as θ̇(0) grows, is. The carrier is still speeding up at the end of the run, so its farthest point "
        "is the last instant, where the core happens to be in the lower hemisphere for "
        + ("every θ̇(0)" if not any(upper) else
           "θ̇(0) = " + ", ".join(r for r, u in zip(rl, upper) if not u))
        + ": that instant does not tell positive from negative θ̇(0)." if tested and not ok else "",
    ))
    return claims


def study_results(runs: StudyRuns) -> dict:
    """The JSON-ready results of a study (what ``results.json`` holds)."""

    def run_entry(run: Run) -> dict:
        key = {"torque_mNm": run.torque_mNm} if run.case == 1 else {"initial_rate_rad_s": run.initial_rate}
        return {**key, **run.summary}

    crit = runs.critical
    defaults = FluidRollParams()
    return {
        "description": "Section V of the paper 'A Fluid-Actuated Driving Mechanism for Rolling Robots', "
                       "reproduced with FluidRoll-v0. Distances are x = R θ (m) at the end of each run; angles "
                       "in rad, rates in rad/s, torques in mN·m, times in s.",
        "model": {
            "params": runs.params.to_dict(),
            "params_changed": {k: v for k, v in runs.params.to_dict().items() if getattr(defaults, k) != v},
            "dt_s": runs.dt,
            "duration_s": runs.duration,
            "env_max_torque_Nm": runs.max_torque,
        },
        "critical_torque_mNm": crit.value_mNm,
        "critical_torque": {
            "value_mNm": crit.value_mNm,
            "circulating_mNm": crit.circulating_mNm,
            "tolerance_mNm": crit.tolerance_mNm,
            "evaluations": crit.evaluations,
            "paper_mNm": PAPER_CRITICAL_TORQUE_MNM,
            "definition": "largest constant torque whose run from rest never takes the core over the top "
                          f"within {runs.duration:g} s (bisection)",
        },
        "case1": {
            "input": f"constant T_m from rest, {runs.duration:g} s",
            "runs": [run_entry(r) for r in runs.case1],
        },
        "case2": {
            "input": f"T_m = {PAPER_EXP_INITIAL_MNM} exp(-t/{PAPER_EXP_TAU:g}) mN·m from rest with θ̇(0), "
                     f"{runs.duration:g} s",
            "runs": [run_entry(r) for r in runs.case2],
        },
        "north_pole_run": run_entry(runs.pole_run),
        "scan": {
            "torque_mNm": runs.scan_torques.tolist(),
            "distance_m": [s["distance_m"] for s in runs.scan_runs],
            "circulations": [s["circulations"] for s in runs.scan_runs],
            "pattern": [s["pattern"] for s in runs.scan_runs],
        },
        "claims": _claims(runs),
        "simulation_seconds": runs.seconds,
    }


_STATUS_CELL = {"reproduced": "yes", "partly reproduced": "partly", "not reproduced": "**no**",
                "not tested": "not tested"}


def claims_markdown(results: dict) -> str:
    """The claims of ``results`` as a Markdown table (paper, ours, reproduced)."""
    lines = ["| case | the paper says | our model (measured) | reproduced |", "| --- | --- | --- | --- |"]
    for c in results["claims"]:
        ours = c["ours"] + (f" *{c['note']}*" if c["note"] else "")
        cells = [str(c["case"]), c["paper"], ours, _STATUS_CELL[c["status"]]]
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines) + "\n"
