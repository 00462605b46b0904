"""Hyper-parameter search spaces of the sweeps (``python train.py --optimize``), one per algorithm.

Each space is a function ``space(trial, n_envs) -> dict``: it asks ``trial`` (an
``optuna.Trial``, or anything with the same ``suggest_*`` methods) for the
parameters in its table and returns them as an entry of a zoo-format
hyper-parameter file (``policy_kwargs`` as a string, as in
``agents/hyperparams/<algo>.yml``). ``n_envs`` is the number of parallel
training envs, which bounds the mini-batch of the on-policy algorithms; given
as -1 (the sweep's envs are not fixed), PPO's space searches it too.

Ranges are written for FluidRoll's tasks: 200-step episodes of 20 ms, a
one-dimensional action in [-1, 1] and a return in metres. "log" means sampled
uniformly in the logarithm. Keys not in a space (``policy``, ``normalize``,
``env_kwargs`` ...) come from the algorithm's hyper-parameter file; values given
with ``--hyperparams`` are fixed and not searched.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["SEARCH_SPACES", "NET_WIDTHS", "NET_DEPTHS", "GROUPS", "ppo", "a2c", "sac", "td3", "tqc", "crossq"]

NET_WIDTHS = (64, 128, 256)
"""Units per hidden layer of the ``net_width`` choices."""
NET_DEPTHS = (2, 3)
"""Hidden layers of the ``net_depth`` choices."""

ACTIVATIONS = {"tanh": "nn.Tanh", "relu": "nn.ReLU"}
"""``activation_fn`` choices, as written in a ``policy_kwargs`` string."""

GAMMAS = [0.95, 0.98, 0.99, 0.995, 0.999]
"""Discount factors searched (per 20 ms step: horizons of about 1 s to 20 s)."""

TARGET_ENTROPIES = (-16.0, -8.0, -4.0, -2.0, -1.0, -0.5, 0.0)
"""Target entropies searched for the SAC-style entropy tuning (per action). The very negative ones let the
tanh-squashed policy sit at the torque bound, where the entropy term otherwise holds it back."""

PPO_N_ENVS = [16, 64, 256, 1024]
"""Parallel training envs searched by PPO (the vector env steps them in one call)."""

GROUPS = {"policy_kwargs": ("net_width", "net_depth", "activation_fn", "log_std_init"),
          "learning_rate": ("lr_schedule",), "gradient_steps": ("gradient_steps_per_step",)}
"""Searched parameters that only build another key: fixing that key (``--hyperparams
policy_kwargs:...``, ``gradient_steps:4``) makes their values irrelevant, so they are not searched."""


def _layers(trial) -> list[int]:
    width = trial.suggest_categorical("net_width", list(NET_WIDTHS))
    return [width] * trial.suggest_categorical("net_depth", list(NET_DEPTHS))


def _learning_rate(trial, low: float, high: float):
    """A constant learning rate, or ``lin_<x>``: a linear decay from x to 0 over the run."""
    rate = trial.suggest_float("learning_rate", low, high, log=True)
    return f"lin_{rate!r}" if trial.suggest_categorical("lr_schedule", ["constant", "linear"]) == "linear" else rate


def _policy_kwargs(trial, on_policy: bool, sde: bool = False, qf: bool = False) -> str:
    layers = _layers(trial)
    activation = ACTIVATIONS[trial.suggest_categorical("activation_fn", list(ACTIVATIONS))]
    if on_policy:
        log_std_init = trial.suggest_float("log_std_init", -2.0, 0.0)
        return (f"dict(net_arch=dict(pi={layers}, vf={layers}), activation_fn={activation}, "
                f"log_std_init={log_std_init!r})")
    arch = f"dict(pi={layers}, qf={layers})" if qf else f"{layers}"
    if sde:  # the state-dependent noise's initial log std; SB3's default is -3
        log_std_init = trial.suggest_float("log_std_init", -4.0, 0.0)
        return f"dict(net_arch={arch}, activation_fn={activation}, log_std_init={log_std_init!r})"
    return f"dict(net_arch={arch}, activation_fn={activation})"


def ppo(trial, n_envs: int) -> dict:
    """PPO's search space.

    ==================  ===============================  ====================================
    parameter           range                            note
    ==================  ===============================  ====================================
    n_envs              16, 64, 256, 1024                parallel envs of the native vector env
    n_steps             16, 32, 64, 128, 256, 512        steps per env per rollout
    batch_size          64, 256, 512, 1024, 4096         at most n_steps * n_envs
    n_epochs            2, 5, 10, 20
    learning_rate       1e-5 .. 3e-3, log
    lr_schedule         constant, linear                 linear: decays to 0 over the run
    gamma               0.95, 0.98, 0.99, 0.995, 0.999
    gae_lambda          0.8, 0.9, 0.92, 0.95, 0.98, 1.0
    clip_range          0.1, 0.2, 0.3, 0.4
    ent_coef            1e-8 .. 1e-1, log
    vf_coef             0.2 .. 1.0
    max_grad_norm       0.3, 0.5, 1, 2, 5
    use_sde             false, true                      gSDE: state-dependent exploration noise
    net_width           64, 128, 256                     units per hidden layer; pi and vf
    net_depth           2, 3                             hidden layers
    activation_fn       tanh, relu
    log_std_init        -2 .. 0                          initial log std of the Gaussian policy
    ==================  ===============================  ====================================

    ``n_envs`` is searched unless it is fixed (``--n-envs`` or ``--hyperparams n_envs:...``);
    the ``n_envs`` argument is then its value.
    """
    n_envs = trial.suggest_categorical("n_envs", PPO_N_ENVS) if n_envs <= 0 else n_envs
    n_steps = trial.suggest_categorical("n_steps", [16, 32, 64, 128, 256, 512])
    batch_size = trial.suggest_categorical("batch_size", [64, 256, 512, 1024, 4096])
    return {
        "n_envs": n_envs,
        "n_steps": n_steps,
        "batch_size": min(batch_size, n_steps * n_envs),
        "n_epochs": trial.suggest_categorical("n_epochs", [2, 5, 10, 20]),
        "learning_rate": _learning_rate(trial, 1e-5, 3e-3),
        "gamma": trial.suggest_categorical("gamma", GAMMAS),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.8, 0.9, 0.92, 0.95, 0.98, 1.0]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3, 0.4]),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.1, log=True),
        "vf_coef": trial.suggest_float("vf_coef", 0.2, 1.0),
        "max_grad_norm": trial.suggest_categorical("max_grad_norm", [0.3, 0.5, 1.0, 2.0, 5.0]),
        "use_sde": trial.suggest_categorical("use_sde", [False, True]),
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
    net_width            64, 128, 256                     units per hidden layer; pi and vf
    net_depth            2, 3                             hidden layers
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


def _off_policy(trial, target: bool = True, sde: bool = True, qf: bool = False) -> dict:
    """The keys the off-policy spaces share; ``target``: the algorithm has target networks (``tau``),
    ``sde``: it takes gSDE, ``qf``: its ``net_arch`` is a ``dict(pi=..., qf=...)``."""
    train_freq = trial.suggest_categorical("train_freq", [1, 4, 8, 16])
    use_sde = trial.suggest_categorical("use_sde", [False, True]) if sde else False
    out = {
        "learning_rate": _learning_rate(trial, 1e-5, 3e-3),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
        "learning_starts": trial.suggest_categorical("learning_starts", [0, 1000, 2000, 5000, 10000]),
        "gamma": trial.suggest_categorical("gamma", GAMMAS),
        "train_freq": train_freq,
        "gradient_steps": train_freq * trial.suggest_categorical("gradient_steps_per_step", [1, 2]),
    }
    if target:
        out["tau"] = trial.suggest_categorical("tau", [0.001, 0.005, 0.01, 0.02, 0.05])
    if sde:
        out["use_sde"] = use_sde
    out["policy_kwargs"] = _policy_kwargs(trial, on_policy=False, sde=use_sde, qf=qf)
    return out


def _entropy(trial) -> dict:
    """SAC-style entropy tuning: the coefficient follows a target entropy (per action; -1 is SB3's 'auto' here)."""
    return {"ent_coef": "auto", "target_entropy": trial.suggest_categorical("target_entropy", list(TARGET_ENTROPIES))}


_OFF_POLICY_TABLE = """
    ========================  ===============================  ==========================================
    parameter                 range                            note
    ========================  ===============================  ==========================================
    learning_rate             1e-5 .. 3e-3, log
    lr_schedule               constant, linear                 linear: decays to 0 over the run
    batch_size                64, 128, 256, 512
    learning_starts           0, 1000, 2000, 5000, 10000       env steps before the first update
    gamma                     0.95, 0.98, 0.99, 0.995, 0.999
    train_freq                1, 4, 8, 16                      steps of the vector env between updates
    gradient_steps_per_step   1, 2                             gradient_steps = train_freq × this
    net_width                 64, 128, 256                     units per hidden layer; actor and critics
    net_depth                 2, 3                             hidden layers
    activation_fn             tanh, relu
    ========================  ===============================  ==========================================
"""


def sac(trial, n_envs: int) -> dict:
    """SAC's search space: the off-policy table, plus

    ===============  ===============================  ==========================================
    parameter        range                            note
    ===============  ===============================  ==========================================
    tau              0.001, 0.005, 0.01, 0.02, 0.05   target-network averaging
    target_entropy   -16, -8, -4, -2, -1, -0.5, 0     the entropy coefficient is tuned to it
    use_sde          false, true                      gSDE: state-dependent exploration noise
    log_std_init     -4 .. 0                          gSDE's initial log std (with use_sde only)
    ===============  ===============================  ==========================================
    """
    return {**_off_policy(trial), **_entropy(trial)}


def tqc(trial, n_envs: int) -> dict:
    """TQC's search space (sb3-contrib; 2 critics of 25 quantiles): the off-policy table, plus

    =============================  ===============================  =================================
    parameter                      range                            note
    =============================  ===============================  =================================
    tau                            0.001, 0.005, 0.01, 0.02, 0.05   target-network averaging
    target_entropy                 -16, -8, -4, -2, -1, -0.5, 0     the entropy coefficient follows it
    top_quantiles_to_drop_per_net  0, 1, 2, 5                       the overestimation control
    use_sde                        false, true                      gSDE
    log_std_init                   -4 .. 0                          gSDE's initial log std
    =============================  ===============================  =================================
    """
    return {**_off_policy(trial), **_entropy(trial),
            "top_quantiles_to_drop_per_net": trial.suggest_categorical("top_quantiles_to_drop_per_net", [0, 1, 2, 5])}


def crossq(trial, n_envs: int) -> dict:
    """CrossQ's search space (sb3-contrib; batch-normalised critics, no target networks): the off-policy
    table, plus

    ==============  ===============================  ==========================================
    parameter       range                            note
    ==============  ===============================  ==========================================
    target_entropy  -16, -8, -4, -2, -1, -0.5, 0     the entropy coefficient follows it
    policy_delay    1, 3                             critic updates per actor update
    ==============  ===============================  ==========================================
    """
    return {**_off_policy(trial, target=False, sde=False, qf=True), **_entropy(trial),
            "policy_delay": trial.suggest_categorical("policy_delay", [1, 3])}


def td3(trial, n_envs: int) -> dict:
    """TD3's search space: the off-policy table, plus

    ===============  ===============================  ==========================================
    parameter        range                            note
    ===============  ===============================  ==========================================
    tau              0.001, 0.005, 0.01, 0.02, 0.05   target-network averaging
    noise_type       normal, ornstein-uhlenbeck       exploration noise on the action
    noise_std        0.05 .. 0.5                      its standard deviation (action units)
    ===============  ===============================  ==========================================
    """
    return {
        **_off_policy(trial, sde=False),
        "noise_type": trial.suggest_categorical("noise_type", ["normal", "ornstein-uhlenbeck"]),
        "noise_std": trial.suggest_float("noise_std", 0.05, 0.5),
    }


for _space in (sac, tqc, crossq, td3):
    _space.__doc__ += _OFF_POLICY_TABLE


SEARCH_SPACES: dict[str, Callable[..., dict]] = {"ppo": ppo, "a2c": a2c, "sac": sac, "td3": td3, "tqc": tqc,
                                                 "crossq": crossq, "ppo_lstm": ppo}
"""The search space of each algorithm of ``fluidroll_env.training.ALGOS`` (RecurrentPPO searches PPO's keys; its
LSTM keeps the size of its hyper-parameter file)."""
