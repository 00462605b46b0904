"""Every entry of agents/hyperparams says where its values come from.

Each entry's comment (the ``#`` lines right above it) names the sweep that chose or kept it, and that sweep is
written up in docs/sweeps.md; an entry no sweep has looked at says so ("not swept").
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted((ROOT / "agents" / "hyperparams").rglob("*.yml"))
SWEEP_NAME = re.compile(r"\b(?:ppo|sac|tqc|crossq|td3|a2c)-[A-Za-z][\w.@-]*[\w]")
ENTRY = re.compile(r"^([A-Za-z][\w.@-]*):\s*$")


def entries(path: Path) -> list[tuple[str, str]]:
    """``(entry name, its comment)`` for each top-level entry of a hyper-parameter file."""
    lines = path.read_text().splitlines()
    out = []
    for i, line in enumerate(lines):
        match = ENTRY.match(line)
        if not match:
            continue
        comment, j = [], i - 1
        while j >= 0 and lines[j].startswith("#"):
            comment.insert(0, lines[j])
            j -= 1
        out.append((match.group(1), "\n".join(comment)))
    return out


def documented_sweeps() -> set[str]:
    text = (ROOT / "docs" / "sweeps.md").read_text()
    return set(re.findall(r"`([\w.@-]+)`", text))


CASES = [(path, name, comment) for path in FILES for name, comment in entries(path)]


def test_the_files_have_entries():
    assert len(FILES) >= 10 and len(CASES) >= 20


@pytest.mark.parametrize("path, name, comment", CASES,
                         ids=[f"{p.relative_to(ROOT / 'agents' / 'hyperparams')}:{n}" for p, n, _ in CASES])
def test_each_entry_names_the_sweep_behind_it(path, name, comment):
    named = set(SWEEP_NAME.findall(comment))
    where = f"{path.relative_to(ROOT)} [{name}]"
    if not named:
        assert "not swept" in comment.lower(), f"{where}: its comment names no sweep and does not say 'not swept'"
        return
    missing = named - documented_sweeps()
    assert not missing, f"{where} names sweeps docs/sweeps.md does not write up: {sorted(missing)}"
