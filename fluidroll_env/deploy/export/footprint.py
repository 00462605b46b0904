"""What an exported policy costs: flash, RAM, multiply-accumulates, and time per step here and on a Cortex-M4.

`footprint` counts the program's weights (flash, 4 bytes a float), its state and scratch vectors
(RAM), its multiply-accumulates and transcendental calls per step, and times the compiled C
step on this computer (``fluidroll_policy_bench.c``, built with ``cc -O2``). `cortex_m4_estimate`
turns the counts into a time on a Cortex-M4F at ``clock_hz``: an estimate, not a measurement
(the assumptions are `M4_CYCLES_PER_MAC` and `M4_CYCLES_PER_TRANSCENDENTAL`).
"""

from __future__ import annotations

import os
import subprocess
import tempfile

from ...control.exported import compile_c
from .c_code import BENCH, SOURCE

__all__ = ["footprint", "footprint_table", "cortex_m4_estimate", "M4_CYCLES_PER_MAC", "M4_CYCLES_PER_TRANSCENDENTAL",
           "M4_CLOCK_HZ"]

M4_CYCLES_PER_MAC = 3.0
"""Cycles per multiply-accumulate of the generated loops on a Cortex-M4F: one VFMA plus two loads from flash
with wait states (an assumption, for an estimate)."""
M4_CYCLES_PER_TRANSCENDENTAL = 100.0
"""Cycles per tanhf, expf or atan2f of a newlib-class libm on a Cortex-M4F (an assumption, for an estimate)."""
M4_CLOCK_HZ = 168e6
"""The clock of the Cortex-M4F the estimate is for (an STM32F4-class chip at 168 MHz)."""


def cortex_m4_estimate(counts: dict, clock_hz: float = M4_CLOCK_HZ) -> float:
    """Estimated microseconds per step on a Cortex-M4F at ``clock_hz`` from `Program.footprint` counts."""
    cycles = counts["macs"] * M4_CYCLES_PER_MAC + counts["transcendental"] * M4_CYCLES_PER_TRANSCENDENTAL + 200.0
    return cycles / clock_hz * 1e6


def _time_c(folder: str, seconds: float) -> float:
    """Nanoseconds per ``fluidroll_policy_step`` of the C export in ``folder``, compiled here with -O2.

    The least of five runs of about ``seconds`` each: the others were slowed by whatever else ran.
    """
    with tempfile.TemporaryDirectory() as build:
        exe = compile_c([os.path.join(folder, SOURCE), os.path.join(folder, BENCH)], os.path.join(build, "bench"))

        def once(calls: int) -> float:
            done = subprocess.run([exe, str(calls)], capture_output=True, text=True, timeout=120, check=True)
            return float(done.stdout.strip())

        calls = max(1000, int(seconds * 1e9 / max(once(1000), 1.0)))
        return min(once(calls) for _ in range(5))


def footprint(program, c_folder: str | None, dt: float, seconds: float = 0.2) -> dict:
    """The footprint of ``program`` (its C export in ``c_folder`` timed if given) at control period ``dt`` (s)."""
    counts = program.footprint()
    out = dict(counts)
    out["ns_per_call"] = _time_c(c_folder, seconds) if c_folder else None
    out["m4_us_estimate"] = cortex_m4_estimate(counts)
    out["m4_share_of_period"] = out["m4_us_estimate"] * 1e-6 / dt
    return out


def footprint_table(rows: list[tuple[str, dict]]) -> str:
    """A Markdown table of ``(name, footprint)`` rows."""
    head = ("| export | flash: weights (bytes) | RAM: state + scratch (bytes) | MACs per step | "
            "tanh/exp/atan2 per step | C step here (ns) | Cortex-M4F 168 MHz, estimated (µs; share of the period) |\n"
            "| --- | --- | --- | --- | --- | --- | --- |\n")
    lines = []
    for name, f in rows:
        ns = "–" if f.get("ns_per_call") is None else f"{f['ns_per_call']:.0f}"
        lines.append(f"| {name} | {f['weights_bytes']:,} | {f['state_bytes']:,} + {f['scratch_bytes']:,} | "
                     f"{f['macs']:,} | {f['transcendental']:,} | {ns} | {f['m4_us_estimate']:.0f} "
                     f"({100 * f['m4_share_of_period']:.2f} %) |")
    return head + "\n".join(lines) + "\n"
