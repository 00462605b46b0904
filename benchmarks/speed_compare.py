"""``python benchmarks/speed.py --compare REV``: this tree against a git revision, side by side.

The revision is checked out into a temporary worktree; one worker process per tree
(`speed_worker.py`, the tree first on ``PYTHONPATH``) makes each env once and then times it on
request. The two are asked in turn, case by case and round by round (the side that goes first
alternates), so that both see the same machine load; the best round of each is kept and the
ratios printed: this tree over the revision, per env class and batch size, with the prototype's
options on and off and on a terrain, and within each tree the options' and the terrain's share
of the plain rate and the single env over Pendulum-v1.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

STEPS = {"single": 20000, "pendulum": 20000, "single-options": 10000, "vector-64": 2000, "vector-1024": 200,
         "vector-4096": 60, "sb3-1024": 200, "vector-4096-options": 60, "vector-4096-terrain": 60}
"""Steps per measurement of each case of `speed_worker.CASES` (batched steps for the vector envs)."""
LABELS = {
    "single": "single env, gym.make(\"FluidRoll-v0\")",
    "pendulum": "Pendulum-v1, gym.make, same actions",
    "single-options": "single env, DC motor + sensors + 30 ms latency",
    "vector-64": "native vector env, N = 64",
    "vector-1024": "native vector env, N = 1024",
    "vector-4096": "native vector env, N = 4096",
    "sb3-1024": "SB3 adapter FluidRollVecEnv, N = 1024",
    "vector-4096-options": "vector env N = 4096, DC motor + sensors + 30 ms latency",
    "vector-4096-terrain": "vector env N = 4096 on a terrain profile (the pit's well)",
}


class Worker:
    """A `speed_worker.py` process measuring the package found at ``tree``."""

    def __init__(self, tree: str):
        env = {**os.environ, "PYTHONPATH": tree + os.pathsep + os.environ.get("PYTHONPATH", "")}
        self.proc = subprocess.Popen([sys.executable, os.path.join(HERE, "speed_worker.py")], cwd=tree, env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        package = json.loads(self.proc.stdout.readline())["package"]
        if not os.path.realpath(package).startswith(os.path.realpath(tree) + os.sep):
            raise RuntimeError(f"the worker for {tree} imported fluidroll_env from {package}")

    def ask(self, case: str, steps: int) -> float | None:
        self.proc.stdin.write(json.dumps({"case": case, "steps": steps}) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the speed worker stopped (exit code {self.proc.wait()})")
        answer = json.loads(line)
        return answer.get("rate")

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def worktree(rev: str) -> str:
    """A temporary detached worktree of ``rev``; ``SystemExit`` naming the revision if git does not know it."""
    path = tempfile.mkdtemp(prefix="fluidroll-speed-")
    shutil.rmtree(path)
    result = subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", path, rev], capture_output=True,
                            text=True)
    if result.returncode != 0:
        raise SystemExit(f"--compare: cannot check out revision {rev!r}: {result.stderr.strip()}")
    return path


def compare(rev: str, repeats: int = 3, cases=None, scale: float = 1.0) -> dict:
    """Best env-steps/s of each case in this tree and in ``rev``: {case: (this, rev or None)}."""
    cases = list(cases or STEPS)
    path = worktree(rev)
    workers = {}
    try:
        workers = {"this": Worker(ROOT), "rev": Worker(path)}
        best = {case: {"this": None, "rev": None} for case in cases}
        for r in range(repeats):
            for case in cases:
                steps = max(3, int(STEPS[case] * scale))
                order = ("this", "rev") if r % 2 == 0 else ("rev", "this")
                for side in order:
                    rate = workers[side].ask(case, steps)
                    if rate is not None and (best[case][side] is None or rate > best[case][side]):
                        best[case][side] = rate
            print(f"round {r + 1}/{repeats} done", file=sys.stderr, flush=True)
        return {case: (v["this"], v["rev"]) for case, v in best.items()}
    finally:
        for w in workers.values():
            w.close()
        subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", path], capture_output=True)


def _fmt(rate):
    return "n/a" if rate is None else f"{rate:,.0f}"


def print_comparison(rev: str, rates: dict) -> None:
    print(f"| env-steps/s | this tree | {rev} | this / {rev} |")
    print("| --- | ---: | ---: | ---: |")
    for case, (this, old) in rates.items():
        ratio = "n/a" if this is None or old is None else f"{this / old:.2f}"
        print(f"| {LABELS[case]} | {_fmt(this)} | {_fmt(old)} | {ratio} |")
    print()

    def share(a, b, side):
        x, y = rates.get(a, (None, None)), rates.get(b, (None, None))
        i = 0 if side == "this" else 1
        return "n/a" if x[i] is None or y[i] is None else f"{x[i] / y[i]:.2f}"

    print(f"| within each tree | this tree | {rev} |")
    print("| --- | ---: | ---: |")
    for label, a, b in (("single env / Pendulum-v1", "single", "pendulum"),
                        ("vector N = 4096: options on / off", "vector-4096-options", "vector-4096"),
                        ("single env: options on / off", "single-options", "single"),
                        ("vector N = 4096: terrain / flat", "vector-4096-terrain", "vector-4096")):
        if a in rates and b in rates:
            print(f"| {label} | {share(a, b, 'this')} | {share(a, b, 'rev')} |")
