"""The ``pd``, ``pd-estimator`` and ``pd-raw`` controller specs (`make_pd`), and the ``k=v`` options of a spec.

Apart from `fluidroll_env.control.specs` so that what builds on a pd controller (a residual policy,
`fluidroll_env.control.residual`) can make one from its spec without the whole spec table.
"""

from __future__ import annotations

from ..envs.registry import TASKS
from .pd import PDController

__all__ = ["PD_KINDS", "pd_gains", "parse_options", "make_pd"]

PD_KINDS = ("pd", "pd-estimator", "pd-raw")
"""The kinds of pd spec: on the state (or the estimate, on sensors), on the estimate, on the raw sensors."""


def pd_gains() -> tuple[str, ...]:
    """The outer-loop gains of every registered task's classical baseline: the options of ``pd`` besides kp, kd."""
    return tuple(dict.fromkeys(name for task in TASKS.values() for name in task.baseline_gains))


def parse_options(spec: str, text: str, allowed: dict) -> dict:
    """Parse ``k=v,k=v`` with each value converted by ``allowed[k]``."""
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in allowed:
            raise ValueError(f"controller {spec!r}: bad option {item!r}; options: {', '.join(allowed)}")
        try:
            out[key] = allowed[key](value.strip())
        except ValueError:
            raise ValueError(f"controller {spec!r}: option {key} has a bad value {value!r}") from None
    return out


def make_pd(spec: str, seed: int = 0) -> PDController:
    """The `PDController` of a spec ``pd[:k=v,...]``, ``pd-estimator[:...]`` or ``pd-raw[:...]``.

    ``seed`` seeds the particle filter (unless the spec sets ``seed=``). Raises ``ValueError``
    naming the spec for another kind or a bad option.
    """
    kind, _, arg = spec.strip().partition(":")
    if kind not in PD_KINDS:
        raise ValueError(f"controller {spec!r} is not a pd controller ({', '.join(PD_KINDS)})")
    allowed = {"kp": float, "kd": float, **dict.fromkeys(pd_gains(), float)}
    if kind == "pd-estimator":
        allowed.update(particles=int, seed=int)
    opts = parse_options(spec, arg, allowed)
    renamed = {"kp": "kp_mNm", "kd": "kd_mNm"}
    source = {"pd": "auto", "pd-estimator": "estimator", "pd-raw": "raw"}[kind]
    if kind != "pd-raw":  # the estimator's own random numbers
        opts.setdefault("seed", seed)
    ctrl = PDController(source=source, **{renamed.get(k, k): v for k, v in opts.items()})
    ctrl.name = spec.strip()
    return ctrl
