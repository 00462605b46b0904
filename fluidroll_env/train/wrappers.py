"""The policies a hyper-parameter file may name beyond SB3's, and the env wrappers each needs.

``policy`` in ``agents/hyperparams/<algo>.yml`` may be one of SB3's names (``MlpPolicy`` ...) or:

==================================  =================  ===========================================
name                                algorithms         what the training envs become
==================================  =================  ===========================================
``AsymmetricMlpPolicy``             ppo, a2c           the privileged observation (`PrivilegedVecEnv`)
``AsymmetricMlpLstmPolicy``         ppo_lstm           the same, for RecurrentPPO
``ResidualMlpPolicy``               ppo, a2c           the residual env of ``policy_kwargs``' ``residual``
``AsymmetricResidualMlpPolicy``     ppo, a2c           both
``TeacherMlpPolicy``                ppo, a2c           the privileged observation, read by the actor too
                                                       (a teacher for `fluidroll_env.train.distill`)
==================================  =================  ===========================================

A residual policy's ``policy_kwargs`` name the classical controller and the largest correction,
e.g. ``"dict(residual='pd-raw', residual_scale=0.25, net_arch=[64, 64])"``
(`fluidroll_env.control.residual`). The wrappers go round the bare `FluidRollVecEnv`, inside
``VecMonitor``, ``VecNormalize`` and ``VecFrameStack``.
"""

from __future__ import annotations

from .hyperparams import HyperparamError

__all__ = ["POLICY_NAMES", "resolve_policy", "wrap_for_policy"]

POLICY_NAMES = {"AsymmetricMlpPolicy": ("ppo", "a2c"), "ResidualMlpPolicy": ("ppo", "a2c"),
                "AsymmetricResidualMlpPolicy": ("ppo", "a2c"), "AsymmetricMlpLstmPolicy": ("ppo_lstm",),
                "TeacherMlpPolicy": ("ppo", "a2c")}
"""FluidRoll's policy names and the algorithms that take each."""


def resolve_policy(policy, algo: str, policy_kwargs: dict | None, source: str) -> tuple[object, dict]:
    """``(the policy to give the algorithm, {"privileged": bool, "residual": spec or None, "scale": float})``.

    Raises ``HyperparamError`` naming ``source`` for a policy the algorithm cannot take or a bad
    residual setting.
    """
    needs = {"privileged": False, "residual": None, "scale": 0.0}
    if not isinstance(policy, str) or policy not in POLICY_NAMES:
        if isinstance(policy_kwargs, dict) and "residual" in policy_kwargs:
            raise HyperparamError(f"{source}: policy_kwargs residual needs policy ResidualMlpPolicy or "
                                  f"AsymmetricResidualMlpPolicy, not {policy!r}")
        return policy, needs
    if algo not in POLICY_NAMES[policy]:
        raise HyperparamError(f"{source}: policy {policy} is for {', '.join(POLICY_NAMES[policy])}, not {algo}")
    if algo == "ppo_lstm":
        from ..control.recurrent_policies import RECURRENT_POLICIES

        cls = RECURRENT_POLICIES[policy]
    else:
        from ..control.policies import POLICIES

        cls = POLICIES[policy]
    needs["privileged"] = policy.startswith("Asymmetric") or policy == "TeacherMlpPolicy"
    if "Residual" in policy:
        from ..control.residual import check_residual

        kwargs = policy_kwargs or {}
        residual, scale = kwargs.get("residual", "pd-raw"), kwargs.get("residual_scale", 0.25)
        try:
            check_residual(residual, scale)
        except ValueError as exc:
            raise HyperparamError(f"{source}: policy_kwargs {exc}") from None
        needs.update(residual=residual, scale=float(scale))
    return cls, needs


def wrap_for_policy(venv, needs: dict, seed: int):
    """``venv`` (a bare `FluidRollVecEnv`) wrapped as the policy of `resolve_policy`'s ``needs`` sees it.

    ``seed`` seeds the residual controllers' estimators (robot i: ``seed + i``).
    """
    if needs["privileged"]:
        from ..envs.privileged import PrivilegedVecEnv

        venv = PrivilegedVecEnv(venv)
    if needs["residual"] is not None:
        from ..control.residual import ResidualVecEnv

        venv = ResidualVecEnv(venv, needs["residual"], needs["scale"], seed=seed)
    return venv
