"""Hyper-parameter files in rl-baselines3-zoo's format, and ``key:value`` command-line pairs.

A file ``agents/hyperparams/<algo>.yml`` maps env ids (or ``default``) to the
algorithm's keyword arguments plus the zoo's own keys: ``n_envs``,
``n_timesteps``, ``policy``, ``normalize``, ``env_kwargs``, ``frame_stack`` (the
policy sees the last k observations side by side, ``VecFrameStack``), and for
off-policy algorithms ``noise_type``/``noise_std``. ``lin_<x>`` values of
``learning_rate`` and ``clip_range`` are linear schedules from x to 0, and
``policy_kwargs`` may be a string such as ``"dict(net_arch=[64, 64])"``, as in
the zoo. The same files therefore drive ``python train.py`` and
``python -m rl_zoo3.train``. An entry ``<env id>@<name>`` is a named preset of that env
(``train.py --preset <name>``), which the zoo ignores.
"""

from __future__ import annotations

import ast
import os
import re
from typing import Any

import numpy as np
import yaml

__all__ = ["HyperparamError", "PRESET_SEPARATOR", "presets", "load_hyperparams", "eval_policy_kwargs",
           "prepare_hyperparams", "parse_key_values", "with_params_file"]

ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "frame_stack", "noise_type", "noise_std")
UNSUPPORTED_KEYS = ("env_wrapper", "callback", "vec_env_wrapper", "normalize_kwargs")


class HyperparamError(ValueError):
    """A hyper-parameter file or value is malformed; the message names the file or key."""


PRESET_SEPARATOR = "@"
"""A preset ``p`` of env id ``e`` is the file's entry ``e@p`` (the zoo reads only the plain ``e``)."""


def presets(path: str, env_id: str) -> list[str]:
    """The names of the presets the hyper-parameter file ``path`` has for ``env_id`` (``<env_id>@<name>`` entries)."""
    with open(path, encoding="utf-8") as f:
        table = yaml.safe_load(f) or {}
    prefix = env_id + PRESET_SEPARATOR
    return sorted(k[len(prefix):] for k in table if isinstance(k, str) and k.startswith(prefix))


def load_hyperparams(path: str, env_id: str, preset: str = "") -> dict:
    """The entry for ``env_id`` (or ``default``) of the zoo-format YAML file ``path``; with ``preset``,
    the entry ``<env_id>@<preset>`` (which must exist)."""
    if not os.path.isfile(path):
        raise HyperparamError(f"hyper-parameter file {path} does not exist")
    try:
        with open(path, encoding="utf-8") as f:
            table = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise HyperparamError(f"hyper-parameter file {path} is not valid YAML{line}: {problem}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise HyperparamError(f"hyper-parameter file {path} cannot be read: {exc}") from None
    if not isinstance(table, dict):
        raise HyperparamError(f"hyper-parameter file {path} must map env ids to settings, got {type(table).__name__}")
    if preset:
        key = f"{env_id}{PRESET_SEPARATOR}{preset}"
        if key not in table:
            found = presets(path, env_id)
            raise HyperparamError(f"hyper-parameter file {path} has no preset {preset!r} for {env_id} (no entry "
                                  f"{key!r}); its presets for {env_id}: {', '.join(found) if found else 'none'}")
        env_id = key
    entry = table.get(env_id, table.get("default"))
    if entry is None:
        raise HyperparamError(
            f"hyper-parameter file {path} has no entry for {env_id!r} and no 'default'; "
            f"entries: {sorted(table)}"
        )
    if not isinstance(entry, dict):
        raise HyperparamError(f"entry {env_id!r} of {path} must be a mapping of settings, got {entry!r}")
    return dict(entry)


def _linear_schedule(initial: float):
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def eval_policy_kwargs(text: str) -> dict:
    """Evaluate a zoo-style ``policy_kwargs`` string with only ``dict``, ``nn`` and ``np`` in scope."""
    import torch.nn as nn

    namespace = {"__builtins__": {}, "dict": dict, "list": list, "tuple": tuple, "nn": nn, "np": np,
                 "True": True, "False": False, "None": None}
    try:
        value = eval(text, namespace)  # noqa: S307 - restricted namespace, as rl-baselines3-zoo does
    except Exception as exc:
        raise HyperparamError(f"policy_kwargs {text!r} cannot be evaluated: {exc}") from None
    if not isinstance(value, dict):
        raise HyperparamError(f"policy_kwargs must evaluate to a dict, got {value!r}")
    return value


def prepare_hyperparams(entry: dict, algo: str, source: str = "hyper-parameters") -> dict[str, Any]:
    """Split a zoo entry into the zoo's keys and the algorithm's keyword arguments.

    Returns a dict with ``n_envs``, ``n_timesteps``, ``policy``, ``normalize``, ``env_kwargs``,
    ``frame_stack`` (an int ≥ 1; 1 without stacking) and ``algo_kwargs`` (ready for the SB3
    constructor, schedules and noise objects built).
    """
    entry = dict(entry)
    bad = sorted(set(entry) & set(UNSUPPORTED_KEYS))
    if bad:
        raise HyperparamError(f"{source}: {bad} are not supported by FluidRoll's trainer (its envs need no wrappers)")
    try:
        out = {
            "n_envs": int(entry.pop("n_envs", 1)),
            "n_timesteps": int(float(entry.pop("n_timesteps", 1e6))),
            "policy": entry.pop("policy", "MlpPolicy"),
            "normalize": entry.pop("normalize", False),
            "env_kwargs": dict(entry.pop("env_kwargs", None) or {}),
        }
        noise_std = float(entry.pop("noise_std", 0.1))
    except (TypeError, ValueError) as exc:
        raise HyperparamError(f"{source}: n_envs, n_timesteps and noise_std must be numbers and env_kwargs "
                              f"a mapping ({exc})") from None
    if out["n_envs"] < 1 or out["n_timesteps"] < 1:
        raise HyperparamError(
            f"{source}: n_envs and n_timesteps must be positive, got {out['n_envs']}, {out['n_timesteps']}"
        )
    if isinstance(out["normalize"], str):
        raise HyperparamError(f"{source}: normalize must be true or false, got {out['normalize']!r}")
    stack = entry.pop("frame_stack", None)
    if stack is None:
        stack = 1
    if isinstance(stack, bool) or not isinstance(stack, int) or not 1 <= stack <= 64:
        raise HyperparamError(f"{source}: frame_stack must be an integer from 1 to 64, got {stack!r}")
    out["frame_stack"] = stack
    noise_type = entry.pop("noise_type", None)
    for key in ("learning_rate", "clip_range"):
        value = entry.get(key)
        if isinstance(value, str):
            if not value.startswith("lin_"):
                raise HyperparamError(f"{source}: {key} must be a number or 'lin_<number>', got {value!r}")
            try:
                entry[key] = _linear_schedule(float(value[4:]))
            except ValueError:
                raise HyperparamError(f"{source}: {key} must be a number or 'lin_<number>', got {value!r}") from None
    if isinstance(entry.get("policy_kwargs"), str):
        entry["policy_kwargs"] = eval_policy_kwargs(entry["policy_kwargs"])
    if isinstance(entry.get("train_freq"), list):
        entry["train_freq"] = tuple(entry["train_freq"])
    if noise_type is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        kinds = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}
        if noise_type not in kinds:
            raise HyperparamError(f"{source}: noise_type must be one of {sorted(kinds)}, got {noise_type!r}")
        entry["action_noise"] = kinds[noise_type](mean=np.zeros(1), sigma=noise_std * np.ones(1))
    _check_algo_kwargs(entry, algo, source)
    out["algo_kwargs"] = entry
    return out


SET_BY_TRAINER = {"seed": "--seed", "device": "--device", "tensorboard_log": "-tb", "verbose": "-v"}
"""Keyword arguments of the algorithm that the trainer sets from its own flags."""


def _check_algo_kwargs(kwargs: dict, algo: str, source: str) -> None:
    """Raise ``HyperparamError`` for a key the algorithm's constructor does not take, listing those it does."""
    import importlib
    import inspect

    from ..control.agents import SB3_ALGOS

    if algo not in SB3_ALGOS:
        return
    package, name = SB3_ALGOS[algo]
    cls = getattr(importlib.import_module(package), name)
    taken = [name for name in inspect.signature(cls.__init__).parameters
             if name not in ("self", "policy", "env", "_init_setup_model", *SET_BY_TRAINER)]
    flags = sorted(set(kwargs) & set(SET_BY_TRAINER))
    if flags:
        raise HyperparamError(f"{source}: {', '.join(flags)} cannot be a hyper-parameter; use "
                              f"{', '.join(SET_BY_TRAINER[k] for k in flags)} instead")
    zoo = [k for k in ZOO_KEYS if "action_noise" in taken or not k.startswith("noise_")]
    # `action_noise` is built from the zoo's noise_type: report it under that name.
    unknown = sorted({"noise_type" if k == "action_noise" else k for k in set(kwargs) - set(taken)})
    if unknown:
        raise HyperparamError(f"{source}: unknown hyper-parameter(s) {unknown} for {cls.__name__}; valid: "
                              f"{', '.join([*zoo, *(k for k in taken if k != 'action_noise')])}")


_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")


def parse_key_values(pairs: list[str] | None, what: str = "--env-kwargs") -> dict:
    """Parse ``["k:v", ...]`` (values as Python literals; bare words as strings) into a dict.

    Raises ``HyperparamError`` naming the malformed pair.
    """
    out: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, text = pair.partition(":")
        if not sep or not key.strip():
            raise HyperparamError(f"{what}: {pair!r} is not of the form key:value")
        key = key.strip()
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            if _BARE_WORD.match(text):
                value = text
            elif text.strip().startswith("dict(") and key == "policy_kwargs":
                value = text  # evaluated later, as in the zoo
            else:
                raise HyperparamError(f"{what}: value {text!r} of {key!r} is not a Python literal") from None
        out[key] = value
    return out


def with_params_file(env_kwargs: dict, params_file: str | None) -> dict:
    """``env_kwargs`` with ``params`` set to every field of the parameter file ``params_file`` (if given).

    The file's values are copied in (not its path), so that a run folder or a results file
    rebuilds the same robot even if the file later changes or moves. Raises ``ValueError``
    naming the file if it cannot be read, or if ``env_kwargs`` already sets ``params``.
    """
    if not params_file:
        return dict(env_kwargs)
    from ..physics.params import FluidRollParams

    if "params" in env_kwargs:
        raise ValueError(f"--params-file {params_file} and --env-kwargs params both set the robot's parameters; "
                         "give one of them")
    return {**env_kwargs, "params": FluidRollParams.from_file(params_file).to_dict()}
