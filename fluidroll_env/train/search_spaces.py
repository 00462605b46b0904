"""Hyper-parameter search spaces of the sweeps (``python train.py --optimize``), one per algorithm.

Each space is a function ``space(trial, n_envs) -> dict``: it asks ``trial`` (an
``optuna.Trial``, or anything with the same ``suggest_*`` methods) for the
parameters in its table and returns them as an entry of a zoo-format
hyper-parameter file (``policy_kwargs`` as a string, as in
``agents/hyperparams/<algo>.yml``). ``n_envs`` is the number of parallel
training envs, which bounds the mini-batch of the on-policy algorithms.

Ranges are written for FluidRoll's tasks: 200-step episodes of 20 ms, a
one-dimensional action in [-1, 1] and a return in metres. "log" means sampled
uniformly in the logarithm. Keys not in a space (``policy``, ``normalize``,
``env_kwargs`` ...) come from the algorithm's hyper-parameter file; values given
with ``--hyperparams`` are fixed and not searched.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["SEARCH_SPACES", "NET_ARCHS", "GROUPS", "ppo", "a2c", "sac", "td3"]

NET_ARCHS = {"small": [64, 64], "medium": [128, 128], "large": [256, 256]}
"""Hidden layers (units per layer) of the ``net_arch`` choices."""

ACTIVATIONS = {"tanh": "nn.Tanh", "relu": "nn.ReLU"}
"""``activation_fn`` choices, as written in a ``policy_kwargs`` string."""

GAMMAS = [0.95, 0.98, 0.99, 0.995, 0.999]
"""Discount factors searched (per 20 ms step: horizons of about 1 s to 20 s)."""

GROUPS = {"policy_kwargs": ("net_arch", "activation_fn", "log_std_init")}
"""Searched parameters that only build another key: fixing that key (``--hyperparams
policy_kwargs:...``) makes their values irrelevant, so they are not searched."""


def _policy_kwargs(trial, on_policy: bool) -> str:
    arch = NET_ARCHS[trial.suggest_categorical("net_arch", list(NET_ARCHS))]
    activation = ACTIVATIONS[trial.suggest_categorical("activation_fn", list(ACTIVATIONS))]
    if on_policy:
        log_std_init = trial.suggest_float("log_std_init", -2.0, 0.0)
        return f"dict(net_arch=dict(pi={arch}, vf={arch}), activation_fn={activation}, log_std_init={log_std_init!r})"
    return f"dict(net_arch={arch}, activation_fn={activation})"


def ppo(trial, n_envs: int) -> dict:
    """PPO's search space.

    ==================  ===============================  ====================================
    parameter           range                            note
    ==================  ===============================  ====================================
    n_steps             64, 128, 256, 512, 1024          steps per env per rollout
    batch_size          32, 64, 128, 256, 512            at most n_steps * n_envs
    n_epochs            5, 10, 20
    learning_rate       1e-5 .. 3e-3, log                constant
    gamma               0.95, 0.98, 0.99, 0.995, 0.999
    gae_lambda          0.8, 0.9, 0.92, 0.95, 0.98, 1.0
    clip_range          0.1, 0.2, 0.3, 0.4
    ent_coef            1e-8 .. 1e-1, log
    vf_coef             0.2 .. 1.0
    max_grad_norm       0.3, 0.5, 1, 2, 5
    net_arch            small, medium, large             64-64, 128-128, 256-256; pi and vf
    activation_fn       tanh, relu
    log_std_init        -2 .. 0                          initial log std of the Gaussian policy
    ==================  ===============================  ====================================
    """
    n_steps = trial.suggest_categorical("n_steps", [64, 128, 256, 512, 1024])
    batch_size = trial.suggest_categorical("batch_size", [32, 64, 128, 256, 512])
    return {
        "n_steps": n_steps,
        "batch_size": min(batch_size, n_steps * n_envs),
        "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
        "gamma": trial.suggest_categorical("gamma", GAMMAS),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.8, 0.9, 0.92, 0.95, 0.98, 1.0]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3, 0.4]),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.1, log=True),
        "vf_coef": trial.suggest_float("vf_coef", 0.2, 1.0),
        "max_grad_norm": trial.suggest_categorical("max_grad_norm", [0.3, 0.5, 1.0, 2.0, 5.0]),
        "policy_kwargs": _policy_kwargs(trial, on_policy=True),
    }


def a2c(trial, n_envs: int) -> dict:
    """A2C's search space.

    ===================  ===============================  ====================================
    parameter            range                            note
    ===================  ===============================  ====================================
    n_steps              8, 16, 32, 64, 128               steps per env per update
    learning_rate        1e-5 .. 3e-3, log                constant
    gamma                0.95, 0.98, 0.99, 0.995, 0.999
    gae_lambda           0.8, 0.9, 0.92, 0.95, 0.98, 1.0
    ent_coef             1e-8 .. 1e-1, log
    vf_coef              0.2 .. 1.0
    max_grad_norm        0.3, 0.5, 1, 2, 5
    normalize_advantage  false, true
    use_rms_prop         true, false                      false: Adam
    net_arch             small, medium, large             64-64, 128-128, 256-256; pi and vf
    activation_fn        tanh, relu
    log_std_init         -2 .. 0                          initial log std of the Gaussian policy
    ===================  ===============================  ====================================
    """
    return {
        "n_steps": trial.suggest_categorical("n_steps", [8, 16, 32, 64, 128]),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
        "gamma": trial.suggest_categorical("gamma", GAMMAS),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.8, 0.9, 0.92, 0.95, 0.98, 1.0]),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.1, log=True),
        "vf_coef": trial.suggest_float("vf_coef", 0.2, 1.0),
        "max_grad_norm": trial.suggest_categorical("max_grad_norm", [0.3, 0.5, 1.0, 2.0, 5.0]),
        "normalize_advantage": trial.suggest_categorical("normalize_advantage", [False, True]),
        "use_rms_prop": trial.suggest_categorical("use_rms_prop", [True, False]),
        "policy_kwargs": _policy_kwargs(trial, on_policy=True),
    }


def _off_policy(trial) -> dict:
    train_freq = trial.suggest_categorical("train_freq", [1, 4, 8, 16, 32])
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
        "buffer_size": trial.suggest_categorical("buffer_size", [100_000, 300_000, 1_000_000]),
        "learning_starts": trial.suggest_categorical("learning_starts", [0, 1000, 5000]),
        "gamma": trial.suggest_categorical("gamma", GAMMAS),
        "tau": trial.suggest_categorical("tau", [0.001, 0.005, 0.01, 0.02, 0.05]),
        "train_freq": train_freq,
        "gradient_steps": train_freq,
        "policy_kwargs": _policy_kwargs(trial, on_policy=False),
    }


def sac(trial, n_envs: int) -> dict:
    """SAC's search space (entropy coefficient tuned automatically, ``ent_coef: auto``).

    ===============  ===============================  ==========================================
    parameter        range                            note
    ===============  ===============================  ==========================================
    learning_rate    1e-5 .. 3e-3, log                constant
    batch_size       64, 128, 256, 512
    buffer_size      1e5, 3e5, 1e6                    transitions
    learning_starts  0, 1000, 5000                    env steps before the first update
    gamma            0.95, 0.98, 0.99, 0.995, 0.999
    tau              0.001, 0.005, 0.01, 0.02, 0.05   target-network averaging
    train_freq       1, 4, 8, 16, 32                  env steps (per env) between updates;
                                                      gradient_steps = train_freq
    net_arch         small, medium, large             64-64, 128-128, 256-256; actor and critics
    activation_fn    tanh, relu
    ===============  ===============================  ==========================================
    """
    return {**_off_policy(trial), "ent_coef": "auto"}


def td3(trial, n_envs: int) -> dict:
    """TD3's search space.

    ===============  ===============================  ==========================================
    parameter        range                            note
    ===============  ===============================  ==========================================
    learning_rate    1e-5 .. 3e-3, log                constant
    batch_size       64, 128, 256, 512
    buffer_size      1e5, 3e5, 1e6                    transitions
    learning_starts  0, 1000, 5000                    env steps before the first update
    gamma            0.95, 0.98, 0.99, 0.995, 0.999
    tau              0.001, 0.005, 0.01, 0.02, 0.05   target-network averaging
    train_freq       1, 4, 8, 16, 32                  env steps (per env) between updates;
                                                      gradient_steps = train_freq
    noise_type       normal, ornstein-uhlenbeck       exploration noise on the action
    noise_std        0.05 .. 0.5                      its standard deviation (action units)
    net_arch         small, medium, large             64-64, 128-128, 256-256; actor and critics
    activation_fn    tanh, relu
    ===============  ===============================  ==========================================
    """
    return {
        **_off_policy(trial),
        "noise_type": trial.suggest_categorical("noise_type", ["normal", "ornstein-uhlenbeck"]),
        "noise_std": trial.suggest_float("noise_std", 0.05, 0.5),
    }


SEARCH_SPACES: dict[str, Callable[..., dict]] = {"ppo": ppo, "a2c": a2c, "sac": sac, "td3": td3, "ppo_lstm": ppo}
"""The search space of each algorithm of ``fluidroll_env.training.ALGOS`` (RecurrentPPO searches PPO's keys; its
LSTM keeps the size of its hyper-parameter file)."""
