"""Training Stable-Baselines3 agents on FluidRoll, in rl-baselines3-zoo's run layout.

`train(config)` is what ``python train.py`` runs. A run lives in
``<log_folder>/<algo>/<env>_<n>/``:

* ``<env>.zip``: the final model (also written on Ctrl-C or SIGTERM);
* ``best_model.zip`` and ``evaluations.npz``: the best model and the periodic
  evaluations (deterministic policy, the same model-selection episodes every time,
  the last one on the final model), with ``best_model_vecnormalize.pkl`` beside the
  best model when ``normalize`` is on;
* ``rl_model_<steps>_steps.zip``: periodic checkpoints (``--save-freq``), with the
  replay buffer beside them for off-policy algorithms;
* ``replay_buffer.pkl`` (off-policy algorithms) and ``<env>/vecnormalize.pkl``
  (when ``normalize`` is on);
* ``<env>/config.yml``, ``<env>/args.yml``, ``<env>/command.txt``: the resolved
  hyper-parameters, the arguments and the command line; ``<env>/summary.json``: the step
  count and wall-clock seconds of the training;
* ``monitor.csv`` and, with ``--tensorboard-log``, TensorBoard logs that include
  the physical diagnostics (distance and passes over the top per episode).

Every file is written atomically (``monitor.csv`` and the TensorBoard logs, which
grow line by line, excepted). Training envs are the batched simulator behind the SB3
adapter; evaluation envs are separate. Seeds follow the protocol of
`fluidroll_env.util.seeds`: training sub-env i of run seed s is seeded
1,000,000 + 10,000 s + i, the evaluations that choose the best model use episodes
10,000 + j, and neither ever meets the test episodes 0–99.

Everything that can be checked before training (algorithm, env id, hyper-parameters,
env keyword arguments, the model to continue) is checked before the run folder is
created; a run that still fails to start removes its folder. Ctrl-C (SIGINT) or SIGTERM
during training saves the model, its replay buffer and normalisation statistics, and
prints the command that continues the run; a second signal while saving is ignored, so
the save always completes. A killed run (SIGKILL) continues from its last checkpoint
with ``-i <run folder>``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import glob
import os
import re
import shlex
import shutil
import signal
import sys
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import yaml

from ..util.atomic import atomic_save, write_json, write_text
from ..util.seeds import SELECTION_SEEDS, selection_seeds, training_seed
from .hyperparams import HyperparamError, load_hyperparams, prepare_hyperparams, with_params_file
from .wrappers import resolve_policy

__all__ = [
    "ALGOS", "TrainConfig", "train", "latest_run_id", "load_model", "resolve_trained_agent", "saved_frame_stack",
    "continue_command", "check_model_file", "algorithm_classes", "stop_signals", "unchecked_distributions",
    "normalized", "stacked",
]


def algorithm_classes() -> dict:
    """The SB3 classes of the algorithms `train` trains, by name (imports Stable-Baselines3 and sb3-contrib)."""
    from sb3_contrib import TQC, CrossQ, RecurrentPPO
    from stable_baselines3 import A2C, PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3, "a2c": A2C, "ppo_lstm": RecurrentPPO, "tqc": TQC, "crossq": CrossQ}


ALGOS = ("ppo", "sac", "tqc", "crossq", "td3", "a2c", "ppo_lstm")
"""The algorithms `train` trains; ``ppo_lstm`` is sb3-contrib's RecurrentPPO (rl-baselines3-zoo's name), ``tqc``
and ``crossq`` sb3-contrib's TQC (truncated quantile critics) and CrossQ (batch-normalised critics without target
networks)."""
OFF_POLICY = ("sac", "tqc", "crossq", "td3")


@dataclass
class TrainConfig:
    """Options of one training run (the command-line flags of ``train.py``)."""

    algo: str = "ppo"
    """Algorithm: ppo, sac, tqc, crossq, td3, a2c or ppo_lstm (RecurrentPPO)."""
    env: str = "FluidRoll-v0"
    """A registered FluidRoll env id."""
    n_timesteps: int = -1
    """Environment steps to train for (-1: the hyper-parameter file's n_timesteps)."""
    seed: int = 0
    """Random seed of the agent (its training envs are seeded from 1,000,000 + 10,000 × seed)."""
    n_envs: int = -1
    """Parallel training envs (-1: the file's n_envs)."""
    env_kwargs: dict = field(default_factory=dict)
    """Keyword arguments of the env (override the file's env_kwargs)."""
    params_file: str = ""
    """A parameter file (JSON or YAML) of the robot to train on; its values become env_kwargs' params."""
    hyperparams: dict = field(default_factory=dict)
    """Hyper-parameters overriding the file's."""
    log_folder: str = "logs"
    """Root folder of the runs."""
    eval_freq: int = 25_000
    """Evaluate the deterministic policy every this many env steps (<= 0: never)."""
    eval_episodes: int = 10
    """Episodes per evaluation."""
    save_freq: int = -1
    """Save a checkpoint every this many env steps (<= 0: never)."""
    trained_agent: str = ""
    """A model .zip (or run folder) to continue training from; the run stacks as many observations as the model
    was trained on (``frame_stack``) unless ``hyperparams`` sets one."""
    device: str = "cpu"
    """Torch device."""
    tensorboard_log: str = ""
    """TensorBoard log folder ('' for none)."""
    conf_file: str = ""
    """Hyper-parameter file (default: agents/hyperparams/<algo>.yml)."""
    preset: str = ""
    """A named preset of the env: the file's entry ``<env>@<preset>`` ('' : the plain ``<env>`` entry)."""
    progress: bool = True
    """Show a progress bar."""
    verbose: int = 1
    """0: quiet, 1: progress and summary."""
    run_folder: str = ""
    """Write the run into this folder (created; it must not hold a run yet) instead of the next
    ``<log_folder>/<algo>/<env>_<n>`` ('' : the numbered folder)."""


def latest_run_id(log_path: str, env_id: str) -> int:
    """The largest n of the run folders ``<log_path>/<env_id>_<n>`` (0 if none), as the zoo counts."""
    best = 0
    for path in glob.glob(os.path.join(glob.escape(log_path), f"{glob.escape(env_id)}_[0-9]*")):
        match = re.fullmatch(re.escape(env_id) + r"_(\d+)", os.path.basename(path))
        if match and os.path.isdir(path):
            best = max(best, int(match.group(1)))
    return best


def new_run_dir(log_path: str, env_id: str) -> str:
    """Create and return the next run folder ``<log_path>/<env_id>_<n>``.

    Creating the folder claims its number, so runs started at the same time never share one.
    """
    os.makedirs(log_path, exist_ok=True)
    n = latest_run_id(log_path, env_id) + 1
    while True:
        path = os.path.join(log_path, f"{env_id}_{n}")
        try:
            os.mkdir(path)
            return path
        except FileExistsError:
            n += 1


def _yaml_dump(data: dict) -> str:
    """Plain YAML with sorted keys: readable by ``yaml.safe_load`` and by rl-baselines3-zoo's tools."""
    return yaml.safe_dump(dict(data), sort_keys=True)


_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip")


def resolve_trained_agent(path: str, env_id: str) -> str:
    """The model file that ``-i`` names: a .zip, or a run folder (its final ``<env>.zip``, else
    its latest checkpoint, else ``best_model.zip``)."""
    if os.path.isdir(path):
        final = os.path.join(path, f"{env_id}.zip")
        if os.path.isfile(final):
            return final
        checkpoints = [(int(m.group(1)), name) for name in os.listdir(path) if (m := _CHECKPOINT.fullmatch(name))]
        if checkpoints:
            return os.path.join(path, max(checkpoints)[1])
        best = os.path.join(path, "best_model.zip")
        if os.path.isfile(best):
            return best
        raise FileNotFoundError(f"run folder {path} holds no {env_id}.zip, checkpoint or best_model.zip")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"trained agent {path} does not exist")
    if not path.endswith(".zip"):
        raise ValueError(f"trained agent {path} must be a .zip saved by Stable-Baselines3")
    return path


def saved_frame_stack(model_path: str, observation_space) -> int | None:
    """How many env observations the model at ``model_path`` sees side by side (``frame_stack``), read from
    the observation space saved in it against one env's ``observation_space``; None where that says nothing
    (a ``Dict`` observation, or sizes that are no whole multiple)."""
    from gymnasium import spaces
    from stable_baselines3.common.save_util import load_from_zip_file

    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        return None
    data, _, _ = load_from_zip_file(model_path, load_data=True, device="cpu")
    saved = (data or {}).get("observation_space")
    if not isinstance(saved, spaces.Box) or len(saved.shape) != 1:
        return None
    stack, rest = divmod(saved.shape[0], observation_space.shape[0])
    return stack if stack >= 1 and rest == 0 else None


def _companion(model_path: str, kind: str, default: str) -> str:
    """The replay buffer or normalisation file saved with ``model_path`` (checkpoints and the best model
    have their own)."""
    folder, name = os.path.split(model_path)
    match = _CHECKPOINT.fullmatch(name)
    if match:
        return os.path.join(folder, f"rl_model_{kind}_{match.group(1)}_steps.pkl")
    if name == "best_model.zip" and kind == "vecnormalize":
        from .callbacks import BEST_NORMALIZATION

        return os.path.join(folder, BEST_NORMALIZATION)
    return default


def _reason(exc: BaseException) -> str:
    """The first line of an exception's message (its type when it has none)."""
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0]}" if text else type(exc).__name__


def check_model_file(algo: str, path: str) -> None:
    """Raise a one-line ``ValueError`` unless ``path`` is an SB3 model archive saved by ``algo``.

    Reads only the archive's directory and its ``data`` entry, so it is cheap; `load_model`
    does the rest.
    """
    import zipfile

    from ..control.agents import detect_algorithm

    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not a Stable-Baselines3 model (not a zip archive; truncated or foreign?)")
    saved_by = detect_algorithm(path)  # a foreign archive raises, naming it
    if saved_by != algo and saved_by in ALGOS:  # (a TD3 run without target noise reads as DDPG: TD3 loads it)
        raise ValueError(f"{path} was saved by {saved_by.upper()}, not {algo.upper()}; pass --algo {saved_by}")


def load_model(algo: str, path: str, **kwargs):
    """Load an SB3 model, turning a truncated or foreign file into a one-line ``ValueError``."""
    check_model_file(algo, path)
    try:
        return algorithm_classes()[algo].load(path, **kwargs)
    except Exception as exc:  # noqa: BLE001 - whatever a damaged file makes SB3 raise
        raise ValueError(f"{path} cannot be loaded as a {algo.upper()} model: {_reason(exc)}") from None


def _load_companion(what: str, path: str, load):
    """``load(path)`` for a replay buffer or normalisation file, with a one-line ``ValueError`` if it fails."""
    try:
        return load(path)
    except Exception as exc:  # noqa: BLE001 - truncated pickles raise anything
        raise ValueError(f"{what} {path} cannot be loaded (truncated or foreign?): {_reason(exc)}; "
                         "move it away to continue without it") from None


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def stop_signals(handler=_raise_keyboard_interrupt):
    """Within the block, SIGINT and SIGTERM call ``handler`` (by default: raise KeyboardInterrupt).

    SIGINT gets its handler even where the process started with it ignored (a background job
    of a non-interactive shell), so that Ctrl-C and ``kill -INT`` always save like SIGTERM.
    Outside the main thread, where signals cannot be handled, it does nothing.
    """
    previous = {}
    try:
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, handler)
    except ValueError:  # not the main thread
        pass
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


@contextlib.contextmanager
def unchecked_distributions():
    """Within the block, torch's probability distributions skip their argument checks (restored after).

    SB3 builds a new action distribution from the policy's outputs at every rollout step and every
    mini-batch, and by default each one checks that its mean is finite and its scale positive: about
    5 % of a PPO run's time on the distance task. The checks change no number, so a run trains to the
    same weights, bit for bit, with them or without. A policy whose outputs turn NaN still stops the
    run: the env raises on a non-finite action.
    """
    from torch.distributions import Distribution

    previous = Distribution._validate_args
    Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        Distribution.set_default_validate_args(previous)


def _make_callbacks(config: TrainConfig, run_dir: str, params_dir: str, eval_env, n_envs: int, total: int,
                    start: int):
    # The evaluations choose the best model: model-selection episodes, never the test ones.
    from .callbacks import CheckpointSaver, Diagnostics, PeriodicEvaluation, ProgressBar

    callbacks = [Diagnostics()]
    if config.progress and config.verbose > 0:
        callbacks.append(ProgressBar(total=total, start=start))
    if config.eval_freq > 0 and eval_env is not None:
        callbacks.append(
            PeriodicEvaluation(
                eval_env, eval_every=config.eval_freq, n_episodes=config.eval_episodes,
                seed=SELECTION_SEEDS.start, run_dir=run_dir, params_dir=params_dir, final_timesteps=start + total,
            )
        )
    if config.save_freq > 0:
        callbacks.append(CheckpointSaver(save_every=config.save_freq, run_dir=run_dir, params_dir=params_dir))
    return callbacks


def save_run_state(model, run_dir: str, params_dir: str, env_id: str, algo: str) -> str:
    """Save the model (and replay buffer, normalisation statistics) atomically; returns the model path.

    The companions are written first, so that a model file present means they are too.
    """
    from stable_baselines3.common.vec_env import unwrap_vec_normalize

    if algo in OFF_POLICY and getattr(model, "replay_buffer", None) is not None:
        atomic_save(model.save_replay_buffer, os.path.join(run_dir, "replay_buffer.pkl"), suffix=".pkl")
    venv = unwrap_vec_normalize(model.get_env())  # under the frame stack, if any
    if venv is not None:
        atomic_save(venv.save, os.path.join(params_dir, "vecnormalize.pkl"))
    path = os.path.join(run_dir, f"{env_id}.zip")
    atomic_save(model.save, path, suffix=".zip")
    return path


_CONTINUE_FLAGS = (
    ("seed", "--seed"), ("n_envs", "--n-envs"), ("log_folder", "-f"), ("eval_freq", "--eval-freq"),
    ("eval_episodes", "--eval-episodes"), ("save_freq", "--save-freq"), ("device", "--device"),
    ("tensorboard_log", "-tb"), ("conf_file", "-conf"), ("verbose", "-v"), ("params_file", "--params-file"),
    ("preset", "--preset"),
)


def continue_command(config: TrainConfig, model_path: str, n_timesteps: int, script: str = "train.py") -> str:
    """The ``train.py`` command that continues ``config``'s run from ``model_path`` for ``n_timesteps`` steps.

    It repeats every option of ``config`` that differs from the default, so the continuation
    trains as the interrupted run did and writes into the same log folder.
    """
    default = TrainConfig()
    args = ["python", script, "--algo", config.algo, "--env", config.env, "-i", model_path, "-n", str(n_timesteps)]
    for name, flag in _CONTINUE_FLAGS:
        value = getattr(config, name)
        if value != getattr(default, name):
            args += [flag, str(value)]
    if not config.progress:
        args.append("--no-progress")
    for name, flag in (("env_kwargs", "--env-kwargs"), ("hyperparams", "--hyperparams")):
        if getattr(config, name):
            args += [flag, *(f"{k}:{v!r}" for k, v in getattr(config, name).items())]
    return shlex.join(args)


def policy_envs(env_id: str, n_envs: int, seed: int, eval_episodes: int, eval_seed: int, env_kwargs: dict,
                needs: dict | None = None):
    """The training envs (``n_envs``, seeded ``seed``) and the evaluation envs (one per episode, inside
    ``VecMonitor``) as the policy of `resolve_policy`'s ``needs`` sees them (`wrap_for_policy`; ``eval_seed`` seeds
    the evaluation envs' residual estimators). The training envs are left for the caller to monitor. Bad env
    keyword arguments raise a one-line ``ValueError``."""
    from stable_baselines3.common.vec_env import VecMonitor

    from ..envs.sb3 import make_sb3_env
    from .wrappers import wrap_for_policy

    needs = needs or {"privileged": False, "residual": None, "scale": 0.0}
    try:
        venv = make_sb3_env(env_id, num_envs=n_envs, seed=seed, monitor=False, **env_kwargs)
        eval_env = make_sb3_env(env_id, num_envs=max(1, eval_episodes), monitor=False, **env_kwargs)
    except TypeError as exc:
        raise ValueError(f"--env-kwargs {env_kwargs}: {exc}") from None
    try:
        venv = wrap_for_policy(venv, needs, seed)
        eval_env = VecMonitor(wrap_for_policy(eval_env, needs, eval_seed))
    except ValueError as exc:
        venv.close()
        eval_env.close()
        raise ValueError(f"{env_id} with this policy: {exc}") from None
    return venv, eval_env


def normalized(venv, eval_env, normalize):
    """Wrap the training and evaluation envs in ``VecNormalize`` when ``normalize`` (the file's key) asks.

    ``normalize`` is False, True or a dict of ``VecNormalize`` keyword arguments; the
    evaluation env keeps its statistics fixed and reports raw rewards.
    """
    if not normalize:
        return venv, eval_env
    from stable_baselines3.common.vec_env import VecNormalize

    kwargs = normalize if isinstance(normalize, dict) else {}
    return VecNormalize(venv, **kwargs), VecNormalize(eval_env, training=False, norm_reward=False, **kwargs)


def stacked(venv, eval_env, frame_stack: int):
    """Wrap the training and evaluation envs in ``VecFrameStack`` (the last ``frame_stack`` observations side by
    side, outside any ``VecNormalize``, as rl-baselines3-zoo does) when ``frame_stack`` > 1."""
    if frame_stack <= 1:
        return venv, eval_env
    from stable_baselines3.common.vec_env import VecFrameStack

    return VecFrameStack(venv, frame_stack), VecFrameStack(eval_env, frame_stack)


def train(config: TrainConfig, hyperparams_dir: str, argv: list[str] | None = None) -> dict:
    """Train an agent as ``config`` says; returns a summary (paths, step count, interrupted?).

    ``hyperparams_dir`` holds ``<algo>.yml``; ``argv`` is recorded in ``command.txt``.
    SIGINT and SIGTERM raise KeyboardInterrupt throughout: during training it saves the run
    and returns (``interrupted`` True); before training it propagates, leaving no run folder.
    """
    with stop_signals():
        return _train(config, hyperparams_dir, argv)


def _train(config: TrainConfig, hyperparams_dir: str, argv: list[str] | None) -> dict:
    import torch
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize, unwrap_vec_normalize

    from ..envs.registry import fluidroll_spec

    if config.algo not in ALGOS:
        raise HyperparamError(f"unknown algorithm {config.algo!r}; choose one of {', '.join(ALGOS)}")
    fluidroll_spec(config.env)  # an unknown env id lists the registered ones
    conf_file = config.conf_file or os.path.join(hyperparams_dir, f"{config.algo}.yml")
    entry = load_hyperparams(conf_file, config.env, config.preset)
    entry.update(config.hyperparams)
    saved_hyperparams = OrderedDict((k, entry[k]) for k in sorted(entry))
    source = f"{conf_file} [{config.env}{'@' + config.preset if config.preset else ''}]"
    prepared = prepare_hyperparams(entry, config.algo, source=source)
    n_envs = config.n_envs if config.n_envs > 0 else prepared["n_envs"]
    n_timesteps = config.n_timesteps if config.n_timesteps > 0 else prepared["n_timesteps"]
    env_kwargs = with_params_file({**prepared["env_kwargs"], **config.env_kwargs}, config.params_file)
    continuing = bool(config.trained_agent)
    env_seed = training_seed(config.seed, n_envs)
    if config.eval_freq > 0:
        selection_seeds(config.eval_episodes)  # checks that they fit the model-selection range
    if config.run_folder and os.path.isdir(config.run_folder) and os.listdir(config.run_folder):
        raise ValueError(f"run folder {config.run_folder} is not empty; remove it or choose another")
    if continuing:
        path = resolve_trained_agent(config.trained_agent, config.env)
        check_model_file(config.algo, path)
    policy, needs = resolve_policy(prepared["policy"], config.algo, prepared["algo_kwargs"].get("policy_kwargs"),
                                   f"{conf_file} [{config.env}]")
    torch.set_num_threads(1)  # small networks: threads cost more than they give on 2 cores
    venv, eval_env = policy_envs(config.env, n_envs, training_seed(config.seed, n_envs), config.eval_episodes,
                                 SELECTION_SEEDS.start, env_kwargs, needs)
    if continuing and "frame_stack" not in config.hyperparams:  # the model's own history, not the file's
        stack = saved_frame_stack(path, venv.observation_space)
        if stack is not None and stack != prepared["frame_stack"]:
            prepared["frame_stack"] = saved_hyperparams["frame_stack"] = stack

    # Everything that can be checked has been: claim the run folder. Should the model still
    # fail to build or load, or a signal arrive, the folder goes again (nothing was trained).
    log_path = os.path.join(config.log_folder, config.algo)
    if config.run_folder:
        run_dir = config.run_folder
        os.makedirs(run_dir, exist_ok=True)
    else:
        run_dir = new_run_dir(log_path, config.env)
    params_dir = os.path.join(run_dir, config.env)
    try:
        os.makedirs(params_dir, exist_ok=True)
        write_text(os.path.join(params_dir, "config.yml"), _yaml_dump(saved_hyperparams))
        args = dataclasses.asdict(config)
        args.update(n_envs=n_envs, n_timesteps=n_timesteps, env_kwargs=env_kwargs)
        write_text(os.path.join(params_dir, "args.yml"),
                   _yaml_dump(OrderedDict((k, args[k]) for k in sorted(args))))
        command = " ".join(shlex.quote(a) for a in (sys.orig_argv if argv is None else ["python", *argv]))
        write_text(os.path.join(params_dir, "command.txt"), command)

        venv = VecMonitor(venv, filename=os.path.join(run_dir, "monitor.csv"),
                          info_keywords=("x", "circulations"))
        venv, eval_env = normalized(venv, eval_env, prepared["normalize"])
        venv, eval_env = stacked(venv, eval_env, prepared["frame_stack"])

        cls = algorithm_classes()[config.algo]
        tensorboard = config.tensorboard_log or None
        if continuing:
            folder = os.path.dirname(path)
            stats = _companion(path, "vecnormalize", os.path.join(folder, config.env, "vecnormalize.pkl"))
            if prepared["normalize"] and os.path.isfile(stats):
                inner = unwrap_vec_normalize(venv)  # under the frame stack, if any
                venv = _load_companion("normalisation statistics", stats, lambda p: VecNormalize.load(p, inner.venv))
                if prepared["frame_stack"] > 1:
                    venv = VecFrameStack(venv, prepared["frame_stack"])
            model = load_model(config.algo, path, env=venv, device=config.device, tensorboard_log=tensorboard)
            buffer = _companion(path, "replay_buffer", os.path.join(folder, "replay_buffer.pkl"))
            if config.algo in OFF_POLICY and os.path.isfile(buffer):
                _load_companion("replay buffer", buffer, model.load_replay_buffer)
            if config.verbose > 0:
                print(f"Continuing {path} from step {model.num_timesteps:,}", flush=True)
        else:
            try:
                model = cls(policy, venv, seed=config.seed, device=config.device,
                            tensorboard_log=tensorboard, verbose=0, **prepared["algo_kwargs"])
            except (TypeError, ValueError, AssertionError) as exc:
                raise HyperparamError(f"{source}: {cls.__name__} rejects the "
                                      f"hyper-parameters: {_reason(exc)}") from None
            venv.seed(env_seed)  # SB3 seeded the envs with the agent's seed: back to the training range
    except BaseException:
        venv.close()
        eval_env.close()
        shutil.rmtree(run_dir, ignore_errors=True)
        raise

    start = model.num_timesteps
    callbacks = _make_callbacks(config, run_dir, params_dir, eval_env, n_envs, n_timesteps, start)
    interrupted = False
    t0 = time.time()
    if config.verbose > 0:
        print(f"Training {config.algo.upper()} on {config.env} for {n_timesteps:,} steps ({n_envs} envs); "
              f"run folder {run_dir}", flush=True)
    try:
        with unchecked_distributions():
            model.learn(n_timesteps, callback=callbacks, reset_num_timesteps=not continuing,
                        tb_log_name=f"{config.env}_{os.path.basename(run_dir).rsplit('_', 1)[1]}")
    except KeyboardInterrupt:
        interrupted = True
    # From here on the run is saved and reported to the end: further signals are ignored.
    with stop_signals(signal.SIG_IGN):
        for cb in callbacks:
            if hasattr(cb, "close"):
                cb.close()
        if interrupted:
            print(f"Interrupted at step {model.num_timesteps:,}: saving the model (further signals are ignored "
                  "until it is written) ...", file=sys.stderr, flush=True)
        model_path = save_run_state(model, run_dir, params_dir, config.env, config.algo)
        seconds = time.time() - t0
        remaining = start + n_timesteps - model.num_timesteps
        if config.verbose > 0:
            state = "Interrupted" if interrupted else "Finished"
            print(f"{state} at step {model.num_timesteps:,} after {seconds:.0f} s; model saved to {model_path}")
        if interrupted and remaining > 0:
            script = argv[0] if argv else "train.py"
            print(f"Continue with: {continue_command(config, model_path, remaining, script)}", flush=True)
        venv.close()
        eval_env.close()
        summary = {
            "num_timesteps": int(model.num_timesteps),
            "start_timesteps": int(start),
            "seconds": round(seconds, 1),
            "interrupted": interrupted,
            "model": os.path.basename(model_path),
        }
        write_json(os.path.join(params_dir, "summary.json"), summary)
    return {
        "run_dir": run_dir,
        "model_path": model_path,
        "best_model_path": os.path.join(run_dir, "best_model.zip"),
        "num_timesteps": int(model.num_timesteps),
        "interrupted": interrupted,
        "seconds": seconds,
        "env_kwargs": env_kwargs,
    }
