"""Trained Stable-Baselines3 agents as controllers: model files, run folders, and the agent itself.

`detect_algorithm` tells which algorithm saved a model file; `resolve_agent` finds the model
of a ``train.py`` run folder (rl-baselines3-zoo's layout); `SB3Agent` acts with it.
"""

from __future__ import annotations

import glob
import json
import os
import pickle
import re
import zipfile

import numpy as np

from .base import Controller

__all__ = ["SB3_ALGOS", "detect_algorithm", "read_zoo_yaml", "resolve_agent", "normalization_file", "SB3Agent"]


SB3_ALGOS = {
    "a2c": ("stable_baselines3", "A2C"), "ddpg": ("stable_baselines3", "DDPG"), "dqn": ("stable_baselines3", "DQN"),
    "ppo": ("stable_baselines3", "PPO"), "sac": ("stable_baselines3", "SAC"), "td3": ("stable_baselines3", "TD3"),
    "ars": ("sb3_contrib", "ARS"), "crossq": ("sb3_contrib", "CrossQ"), "qrdqn": ("sb3_contrib", "QRDQN"),
    "tqc": ("sb3_contrib", "TQC"), "trpo": ("sb3_contrib", "TRPO"), "ppo_lstm": ("sb3_contrib", "RecurrentPPO"),
}
"""Algorithms an agent file may come from: name → (package, class)."""


def detect_algorithm(path: str) -> str:
    """The algorithm (a key of `SB3_ALGOS`) that saved the SB3 model ``path``, read from its ``data``.

    The policy's module names it (``stable_baselines3.sac.policies`` → sac, a recurrent policy of
    sb3-contrib → ppo_lstm); for the shared actor-critic policy the saved hyper-parameters decide
    (``clip_range``: ppo,
    ``cg_max_steps``: trpo, else a2c), and DDPG is told from TD3 by its policy delay of 1
    with no target smoothing.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        raise ValueError(f"{path} is not a Stable-Baselines3 model file, or not all of one (truncated or foreign?): "
                         f"{type(exc).__name__}: {exc}") from None
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    if (module.startswith("sb3_contrib.") or module.startswith("fluidroll_env.")) and "recurrent" in module:
        return "ppo_lstm"  # RecurrentPPO, the only recurrent algorithm, named as in rl-baselines3-zoo
    parts = module.split(".")
    algo = parts[1] if len(parts) >= 3 and parts[-1] == "policies" else "common"
    if module.startswith("fluidroll_env."):  # the package's own actor-critic policies (`control.policies`)
        algo = "common"
    if algo == "common":
        if "clip_range" in data:
            return "ppo"
        if "cg_max_steps" in data:
            return "trpo"
        if "normalize_advantage" in data or "gae_lambda" in data:
            return "a2c"
        raise ValueError(f"cannot tell which algorithm saved {path}; name it as <algo>:{path}")
    if algo == "td3" and data.get("policy_delay") == 1 and not data.get("target_policy_noise"):
        return "ddpg"
    if algo not in SB3_ALGOS:
        raise ValueError(f"{path} was saved by {module.split('.')[0]}.{algo}, which is not supported; "
                         f"supported: {', '.join(sorted(SB3_ALGOS))}")
    return algo


def read_zoo_yaml(path: str):
    """Read a YAML file written by rl-baselines3-zoo or ``train.py`` (plain, or the zoo's OrderedDict tags)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def ordered_dict(loader, suffix, node):
        pairs = loader.construct_sequence(node, deep=True)
        items = pairs[0] if len(pairs) == 1 and isinstance(pairs[0], list) else pairs
        return {k: v for k, v in items}

    def other(loader, suffix, node):
        if isinstance(node, yaml.MappingNode):
            return loader.construct_mapping(node, deep=True)
        if isinstance(node, yaml.SequenceNode):
            return loader.construct_sequence(node, deep=True)
        return loader.construct_scalar(node)

    Loader.add_multi_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered_dict)
    Loader.add_multi_constructor("tag:yaml.org,2002:python/", other)
    with open(path, encoding="utf-8") as f:
        return yaml.load(f, Loader=Loader)  # noqa: S506 - a SafeLoader subclass


def _read_run_yaml(path: str) -> dict:
    try:
        loaded = read_zoo_yaml(path)
    except Exception as exc:
        raise ValueError(f"{path} cannot be read: {exc}") from None
    return loaded if isinstance(loaded, dict) else {}


def _run_files(run_dir: str) -> tuple[str | None, dict, dict]:
    """``(env id, args, config)`` of a ``train.py`` run folder: its ``<env>/args.yml`` and ``<env>/config.yml``.

    The env id is read from the folder name ``<env>_<n>`` when it has that form, else from the one
    sub-folder holding ``args.yml`` (a run written into a named folder, as the multi-seed benchmark does).
    """
    name = os.path.basename(os.path.normpath(run_dir))
    env_id = name.rsplit("_", 1)[0] if name.rsplit("_", 1)[-1].isdigit() else name
    params_dirs = [os.path.join(run_dir, env_id), run_dir]
    if not os.path.isfile(os.path.join(run_dir, env_id, "args.yml")):
        found = sorted(glob.glob(os.path.join(glob.escape(run_dir), "*", "args.yml")))
        if len(found) == 1:
            params_dirs.insert(0, os.path.dirname(found[0]))
            env_id = os.path.basename(os.path.dirname(found[0]))
    args = config = {}
    for folder in params_dirs:
        if os.path.isfile(os.path.join(folder, "args.yml")):
            args = _read_run_yaml(os.path.join(folder, "args.yml"))
            if os.path.isfile(os.path.join(folder, "config.yml")):
                config = _read_run_yaml(os.path.join(folder, "config.yml"))
            break
    else:
        return env_id, {}, {}
    return args.get("env", env_id), args, config


_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip")


def normalization_file(model_path: str, env_id: str | None) -> str:
    """Where ``train.py`` saves the observation-normalisation statistics that go with a model of a run.

    ``best_model.zip``: ``best_model_vecnormalize.pkl`` beside it (the statistics of its step);
    ``rl_model_<n>_steps.zip``: ``rl_model_vecnormalize_<n>_steps.pkl``; the final ``<env>.zip``:
    ``<env>/vecnormalize.pkl`` (rl-baselines3-zoo's place); any other ``<name>.zip``:
    ``<name>_vecnormalize.pkl`` beside it.
    """
    folder, name = os.path.split(model_path)
    match = _CHECKPOINT.fullmatch(name)
    if match:
        return os.path.join(folder, f"rl_model_vecnormalize_{match.group(1)}_steps.pkl")
    if env_id is not None and name == f"{env_id}.zip":
        return os.path.join(folder, env_id, "vecnormalize.pkl")
    return os.path.join(folder, f"{name[:-4] if name.endswith('.zip') else name}_vecnormalize.pkl")


def resolve_agent(path: str, algo: str | None = None) -> dict:
    """Where an agent spec's model is, which algorithm saved it, and the statistics it observes through.

    ``path`` is an SB3 ``.zip`` or a run folder ``logs/<algo>/<env>_<n>/`` (rl-baselines3-zoo's
    layout, as ``train.py`` writes it): there ``best_model.zip`` is preferred, else
    ``<env>.zip``; the algorithm is ``algo`` if given, else the ``algo`` of ``<env>/args.yml``,
    else the folder above the run folder, else read from the model file.

    A model of a run trained with ``normalize: true`` observes through the normalisation
    statistics saved with it (`normalization_file`); if they are missing, ``ValueError``: on raw
    observations such an agent would be benchmarked wrongly. A model file outside a run uses
    ``<name>_vecnormalize.pkl`` if it lies beside it.

    Returns ``{"model": file, "algo": name, "run_dir": folder or None, "env_id": id or None,
    "env_kwargs": the run's env kwargs or None, "normalization": statistics file or None}``.
    """
    info = {"model": None, "algo": algo, "run_dir": None, "env_id": None, "env_kwargs": None, "normalization": None}
    if os.path.isdir(path):
        run_dir = os.path.normpath(path)
        env_id, args, config = _run_files(run_dir)
        for model in ("best_model.zip", f"{env_id}.zip"):
            if os.path.isfile(os.path.join(run_dir, model)):
                info["model"] = os.path.join(run_dir, model)
                break
        else:
            raise ValueError(f"run folder {path} holds neither best_model.zip nor {env_id}.zip")
    elif os.path.isfile(path):
        info["model"] = path
        run_dir = os.path.dirname(os.path.abspath(path))
        env_id, args, config = _run_files(run_dir)
        if not args:
            run_dir = env_id = None
    else:
        raise ValueError(f"agent {path!r}: no such file or folder")
    if run_dir is not None:
        info.update(run_dir=run_dir, env_id=env_id, env_kwargs=args.get("env_kwargs"))
        if info["algo"] is None:
            parent = os.path.basename(os.path.dirname(os.path.abspath(run_dir))).lower()
            info["algo"] = args.get("algo") or (parent if parent in SB3_ALGOS else None)
    stats = normalization_file(info["model"], env_id)
    if config.get("normalize") if run_dir is not None else False:
        if not os.path.isfile(stats):
            raise ValueError(f"{info['model']} was trained with normalize: true, but the normalisation statistics "
                             f"saved with it ({stats}) are missing; on raw observations it would be benchmarked "
                             "wrongly")
        info["normalization"] = stats
    elif run_dir is None and os.path.isfile(stats):
        info["normalization"] = stats
    if info["algo"] is None:
        info["algo"] = detect_algorithm(info["model"])
    info["algo"] = str(info["algo"]).lower()
    if info["algo"] not in SB3_ALGOS:
        raise ValueError(f"agent {path!r}: unknown algorithm {info['algo']!r}; known: {', '.join(sorted(SB3_ALGOS))}")
    return info


class SB3Agent(Controller):
    """A trained Stable-Baselines3 agent, acting deterministically.

    ``act`` returns ``model.predict(obs, deterministic=True)``, on the raw observations, or on
    the observations normalised with the statistics saved with the model when its run was
    trained with ``normalize: true`` (see `resolve_agent`; they are fixed, as in SB3's
    evaluation). ``path`` is a model ``.zip`` or a run folder.

    ``act`` returns ``model.predict(obs, deterministic=True)``; no normalisation wrapper is
    applied. ``path`` is a model ``.zip`` or a run folder (see `resolve_agent`).

    Two kinds of agents need more than the observation, and the model file says so
    (`fluidroll_env.control.policies`): one trained with a privileged critic observes a ``Dict``
    whose ``"critic"`` part its actor never reads, so the agent feeds the actor the env's
    observation and the critic zeros; a residual policy corrects a classical controller, which
    the agent builds from the spec saved in the model (``residual``, e.g. ``pd`` with its
    particle filter) and runs beside it, exactly as training did.

    Two kinds of agents remember: one trained on a short history of observations
    (``frame_stack`` in its hyper-parameters: ``VecFrameStack``), whose observation space is
    k env observations side by side, and a recurrent one (``ppo_lstm``, RecurrentPPO), whose
    LSTM state carries the past. The agent keeps that history or state itself, exactly as the
    training wrappers did (the k − 1 older slots zero at an episode's start; the LSTM state
    reset), and starts it afresh at every `reset`.
    """

    def __init__(self, path: str, algo: str | None = None, name: str | None = None, device: str = "cpu"):
        super().__init__()
        import importlib

        self.source = resolve_agent(path, algo)
        self.algo = self.source["algo"]
        package, cls_name = SB3_ALGOS[self.algo]
        try:
            cls = getattr(importlib.import_module(package), cls_name)
        except ImportError as exc:
            raise ValueError(f"agent {path!r} needs {package} ({exc})") from None
        model_path = self.source["model"]
        if not zipfile.is_zipfile(model_path):
            raise ValueError(f"{model_path} is not a Stable-Baselines3 model (not a zip archive: truncated or "
                             "foreign?)")
        # Schedules saved as closures may not unpickle elsewhere; prediction does not need them.
        custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
        try:
            self.model = cls.load(model_path, device=device, custom_objects=custom)
        except Exception as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{model_path} cannot be loaded as a {cls_name} model: {reason}") from None
        self.normalization = None
        if self.source["normalization"] is not None:
            try:
                with open(self.source["normalization"], "rb") as f:
                    self.normalization = pickle.load(f)  # a VecNormalize without its env, as SB3 saves it
                self.normalization.training = False
                # the statistics of one env observation: under a frame stack they are not the model's shape
                self.normalization.normalize_obs(np.zeros(np.shape(self.normalization.obs_rms.mean), dtype=np.float32))
            except Exception as exc:
                raise ValueError(f"normalisation statistics {self.source['normalization']} cannot be loaded "
                                 f"(truncated or foreign?): {type(exc).__name__}: {exc}") from None
        self.name = name or path
        self._privileged_parts(model_path)
        self.recurrent = self.algo == "ppo_lstm"
        self.n_stack = 1
        self._history = None
        self._state = None
        self._episode_start = True

    def _privileged_parts(self, model_path: str) -> None:
        """What the policy needs beside the observation: a privileged critic's part (never read by the actor:
        zeros at run time) and a residual policy's classical controller, both named in the model file."""
        from gymnasium import spaces

        space = self.model.observation_space
        self.privileged = isinstance(space, spaces.Dict)
        self.actor_space = space
        self._critic = None
        if self.privileged:
            from ..envs.privileged import ACTOR, CRITIC

            if set(space.spaces) != {ACTOR, CRITIC}:
                raise ValueError(f"{model_path} observes a Dict {sorted(space.spaces)}; FluidRoll's agents observe a "
                                 f"Box or the privileged Dict ({ACTOR!r}, {CRITIC!r})")
            if CRITIC in getattr(getattr(self.model.policy, "pi_features_extractor", None), "keys", ()):
                raise ValueError(f"{model_path} is a privileged teacher (its actor reads the true state): it is not "
                                 "a controller of the robot; distil it with python -m fluidroll_env.train.distill")
            self.actor_space = space[ACTOR]
            self._critic = np.zeros(space[CRITIC].shape, dtype=np.float32)  # the actor never reads it
        self.residual = None
        spec = getattr(self.model.policy, "residual", None)
        if spec is not None:
            from .residual import ResidualDriver

            self.residual = ResidualDriver(spec, self.model.policy.residual_scale)

    def prepare(self, env, seeds) -> None:
        self._check(env)

    def _check(self, env) -> None:
        """The model's spaces against the env's; sets ``n_stack``, the number of observations it sees at once."""
        space, want = self.actor_space, env.observation_space
        have = space.shape
        low = want.low
        if self.residual is not None:  # the controller's command (and estimate) after the env's observation
            low = np.concatenate([want.low, np.full(self.residual.feature_size(env), -10.0, dtype=np.float32)])
        if have == low.shape:
            self.n_stack = 1
        elif len(have) == len(low.shape) == 1 and have[0] % low.shape[0] == 0 and any(
                np.array_equal(space.low, spread(low, have[0] // low.shape[0]))
                for spread in (np.repeat, np.tile)):
            # VecFrameStack: k observations side by side, oldest first (its space's bounds are np.repeat's)
            self.n_stack = have[0] // low.shape[0]
        else:
            extra = " (with the residual controller's entries)" if self.residual is not None else ""
            raise ValueError(f"agent {self.name!r} observes shape {have}, the env gives {want.shape}{extra}")
        if self.normalization is not None and np.shape(self.normalization.obs_rms.mean) not in (want.shape,
                                                                                               low.shape):
            raise ValueError(f"agent {self.name!r} normalises observations of shape "
                             f"{np.shape(self.normalization.obs_rms.mean)}, the env gives {want.shape}")
        if self.model.action_space.shape != env.action_space.shape:
            raise ValueError(f"agent {self.name!r} acts with shape {self.model.action_space.shape}, "
                             f"the env takes {env.action_space.shape}")

    def reset(self, env) -> None:
        super().reset(env)
        self._check(env)
        if self.residual is not None:
            self.residual.reset(env)
        self._history = None
        self._state = None
        self._episode_start = True

    def observation(self, obs) -> np.ndarray:
        """What the model sees: ``obs``, or with frame stacking the last k observations side by side."""
        obs = np.asarray(obs, dtype=np.float32)
        if self.n_stack == 1:
            return obs
        if self._history is None:
            self._history = np.zeros(self.n_stack * obs.shape[0], dtype=np.float32)
        else:
            self._history = np.roll(self._history, -obs.shape[0])
        self._history[-obs.shape[0]:] = obs
        return self._history.copy()

    def act(self, obs, info):
        if self.residual is not None:  # the classical command first, on the raw observation
            _, features = self.residual.base(obs, info)
            obs = np.concatenate([np.asarray(obs, dtype=np.float32), features])
        if self.normalization is not None:
            if self.privileged:
                from ..envs.privileged import ACTOR, CRITIC

                obs = self.normalization.normalize_obs({ACTOR: obs, CRITIC: self._critic})[ACTOR].astype(np.float32)
            else:
                obs = self.normalization.normalize_obs(obs).astype(np.float32)
        seen = self.observation(obs)  # the frame stack sits outside the normalisation, as in training
        if self.privileged:
            from ..envs.privileged import ACTOR, CRITIC

            seen = {ACTOR: seen, CRITIC: self._critic}
        if self.recurrent:
            action, self._state = self.model.predict(seen, state=self._state,
                                                     episode_start=np.array([self._episode_start]),
                                                     deterministic=True)
            self._episode_start = False
        else:
            action, _ = self.model.predict(seen, deterministic=True)
        if self.residual is not None:
            return self.residual.issue(action)
        return np.asarray(action, dtype=np.float32).reshape(1)

    def details(self) -> dict:
        return {"algo": self.algo, "model": self.source["model"], "run_dir": self.source["run_dir"],
                "trained_env_id": self.source["env_id"], "trained_env_kwargs": self.source["env_kwargs"],
                "normalization": self.source["normalization"], "num_timesteps": int(self.model.num_timesteps),
                "frame_stack": self.n_stack, "recurrent": self.recurrent, "privileged_critic": self.privileged,
                "residual": None if self.residual is None else self.residual.spec,
                "residual_scale": None if self.residual is None else self.residual.scale,
                "needs_estimator": self.residual is not None and self.residual.estimates()}
