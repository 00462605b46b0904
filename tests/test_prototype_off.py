"""With every prototype option off, the envs are bit for bit what they were before the options existed.

The fingerprints in ``tests/data/golden_v0.json`` were recorded from the code before latency, the
DC motor and the sensors were added (see ``golden_cases.py``); each case is rerun here and its
arrays must hash to the same bytes.
"""

from __future__ import annotations

import json

import pytest
from golden_cases import GOLDEN_PATH, cases, fingerprint

with open(GOLDEN_PATH, encoding="utf-8") as f:
    GOLDEN = json.load(f)
CASES = cases()


def test_every_recorded_case_is_run():
    assert sorted(CASES) == sorted(GOLDEN)


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_options_off_reproduce_the_recorded_trajectories_bit_for_bit(name):
    got = fingerprint(CASES[name]())
    want = GOLDEN[name]
    assert sorted(got) == sorted(want)
    for key in want:
        assert got[key]["sha256"] == want[key]["sha256"], (
            f"{name}: {key} differs from the recorded trajectory (last row now {got[key]['last']}, "
            f"recorded {want[key]['last']})"
        )
