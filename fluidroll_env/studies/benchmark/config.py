"""What a multi-seed benchmark is: its options, its cells, and the settings every worker must share."""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
from dataclasses import dataclass, field

from ...train.hyperparams import PRESET_SEPARATOR, HyperparamError, load_hyperparams, prepare_hyperparams
from ...util.seeds import benchmark_seeds, selection_seeds, training_seed

__all__ = ["BenchmarkConfig", "HYPERPARAMS_DIR", "Cell", "DEFAULT_REFERENCE", "split_algo", "train_command",
           "validate"]

HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "agents", "hyperparams")
"""The shipped hyper-parameter files (``agents/hyperparams/<algo>.yml`` of the repository)."""
DEFAULT_REFERENCE = "best-plan"
"""The trajectory-optimisation reference, one cell per warm start of its ``warm_starts``."""


@dataclass
class BenchmarkConfig:
    """Options of a multi-seed benchmark (the flags of ``python -m fluidroll_env.benchmark``)."""

    env: str = "FluidRoll-v0"
    """A registered FluidRoll env id."""
    algos: tuple[str, ...] = ("ppo", "sac")
    """Algorithms to train: names of ``train.py --algo``, each optionally with a preset, ``<algo>@<preset>``
    (the hyper-parameter file's entry ``<env>@<preset>``, ``train.py --preset``)."""
    seeds: int = 10
    """Training seeds per algorithm: run seeds 0 … seeds − 1."""
    episodes: int = 20
    """Test episodes: seeds 0 … episodes − 1 (at most 100)."""
    eval_episodes: int = 10
    """Model-selection episodes of each evaluation during training (seeds 10,000 + j)."""
    eval_points: int = 20
    """Evaluations during each training run (every n_timesteps / eval_points steps, the last on the final model)."""
    n_timesteps: int = -1
    """Env steps per run (-1: each algorithm's n_timesteps in its hyper-parameter file)."""
    n_envs: int = -1
    """Training envs per run (-1: the hyper-parameter file's)."""
    env_kwargs: dict = field(default_factory=dict)
    """Keyword arguments of the env (override the hyper-parameter file's env_kwargs)."""
    hyperparams_dir: str = ""
    """Folder of the ``<algo>.yml`` files ('' : the shipped agents/hyperparams)."""
    controllers: tuple[str, ...] = ("pd", "const:best", "const:0.27")
    """Controllers run on the same test episodes (specs of evaluate.py; pd and const:best are always run)."""
    reference: str = DEFAULT_REFERENCE
    """The best-plan spec whose restarts (one cell each) make score 1 of the normalised score."""
    out: str = ""
    """Output folder ('' : benchmark/<env>); the runs go to <out>/runs/<algo>/seed_<s>/."""
    storage: str = ""
    """Optuna storage URL of the grid ('' : SQLite file <out>/grid.db; postgresql://... for many machines)."""
    study_name: str = ""
    """Name of the grid's study ('' : benchmark-<env>)."""
    workers: int = -1
    """Worker processes on this machine (-1: one per core; 0: work in this process)."""
    bootstrap_reps: int = 50_000
    """Bootstrap resamples of the confidence intervals (the sample-efficiency curves and profiles use 2,000)."""
    device: str = "cpu"
    """Torch device."""
    progress: bool = True
    """Show the grid's progress."""
    report: bool = True
    """Write the statistics, tables and figures once the grid is complete."""

    @property
    def folder(self) -> str:
        return self.out or os.path.join("benchmark", self.env)

    @property
    def hyperparams_folder(self) -> str:
        return self.hyperparams_dir or os.path.normpath(HYPERPARAMS_DIR)

    @property
    def name(self) -> str:
        return self.study_name or f"benchmark-{self.env}"

    def worker_count(self) -> int:
        return (os.cpu_count() or 1) if self.workers < 0 else self.workers

    def test_seeds(self) -> list[int]:
        return benchmark_seeds(self.episodes)

    def selection_seeds(self) -> list[int]:
        return selection_seeds(self.eval_episodes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Cell:
    """One piece of the grid: ``kind`` "train" (``algo``, ``seed``) or "reference" (``warm_start``)."""

    kind: str
    algo: str = ""
    seed: int = -1
    warm_start: str = ""

    @property
    def key(self) -> str:
        """The cell's name in the study: ``train/<algo>/<seed>`` or ``reference/<warm start>``."""
        return f"train/{self.algo}/{self.seed}" if self.kind == "train" else f"reference/{self.warm_start}"

    @classmethod
    def parse(cls, key: str) -> Cell:
        parts = key.split("/", 2)
        if parts[0] == "train" and len(parts) == 3:
            return cls("train", algo=parts[1], seed=int(parts[2]))
        if parts[0] == "reference" and len(parts) == 2:
            return cls("reference", warm_start=parts[1])
        raise ValueError(f"not a benchmark cell: {key!r}")


def split_algo(name: str) -> tuple[str, str]:
    """``(algorithm, preset)`` of an entry of ``--algos``: ``"ppo@fast"`` → ``("ppo", "fast")``, ``"sac"`` →
    ``("sac", "")``."""
    algo, _, preset = name.partition(PRESET_SEPARATOR)
    return algo, preset


def resolved_algorithm(config: BenchmarkConfig, name: str) -> dict:
    """The settings every run of ``name`` (an algorithm, or ``<algo>@<preset>``) trains with: the file's entry,
    steps, envs, evaluation period."""
    algo, preset = split_algo(name)
    conf_file = os.path.join(config.hyperparams_folder, f"{algo}.yml")
    entry = load_hyperparams(conf_file, config.env, preset)
    prepared = prepare_hyperparams(dict(entry), algo, source=f"{conf_file} [{config.env}{'@' * bool(preset)}{preset}]")
    n_timesteps = config.n_timesteps if config.n_timesteps > 0 else prepared["n_timesteps"]
    n_envs = config.n_envs if config.n_envs > 0 else prepared["n_envs"]
    training_seed(max(config.seeds - 1, 0), n_envs)  # checks the envs fit the training seed range
    return {"entry": {k: entry[k] for k in sorted(entry)}, "conf_file": os.path.abspath(conf_file),
            "algo": algo, "preset": preset,
            "n_timesteps": int(n_timesteps), "n_envs": int(n_envs),
            "eval_freq": max(1, int(n_timesteps) // config.eval_points)}


def train_command(config: BenchmarkConfig, name: str, seed: int, settings: dict) -> list[str]:
    """The ``train.py`` command that trains the same run as cell (``name``, ``seed``) (into logs/ instead)."""
    algo, preset = split_algo(name)
    args = ["python", "train.py", "--algo", algo, "--env", config.env, "--seed", str(seed),
            "--eval-freq", str(settings["eval_freq"]), "--eval-episodes", str(config.eval_episodes)]
    if preset:
        args += ["--preset", preset]
    if config.n_timesteps > 0:
        args += ["-n", str(config.n_timesteps)]
    if config.n_envs > 0:
        args += ["--n-envs", str(config.n_envs)]
    if config.env_kwargs:
        args += ["--env-kwargs", *(f"{k}:{v!r}" for k, v in config.env_kwargs.items())]
    if config.hyperparams_dir:
        args += ["-conf", os.path.join(config.hyperparams_dir, f"{algo}.yml")]
    return args


def benchmark_command(config: BenchmarkConfig) -> str:
    """The command line that runs ``config`` (its non-default options), for the reports."""
    default = BenchmarkConfig()
    args = ["python", "-m", "fluidroll_env.benchmark", "--env", config.env, "--algos", *config.algos]
    flags = (("seeds", "--seeds"), ("episodes", "--episodes"), ("eval_episodes", "--eval-episodes"),
             ("eval_points", "--eval-points"), ("n_timesteps", "-n"), ("n_envs", "--n-envs"),
             ("hyperparams_dir", "--hyperparams-dir"), ("reference", "--reference"), ("out", "--out"),
             ("study_name", "--study-name"), ("bootstrap_reps", "--bootstrap-reps"))
    for name, flag in flags:
        value = getattr(config, name)
        if value != getattr(default, name):
            args += [flag, str(value)]
    if tuple(config.controllers) != default.controllers:
        args += ["--controllers", *config.controllers]
    if config.env_kwargs:
        args += ["--env-kwargs", *(f"{k}:{v!r}" for k, v in config.env_kwargs.items())]
    if config.storage:
        args += ["--storage", re.sub(r"://([^:/@]*):[^@]*@", r"://\1:***@", config.storage)]
    return shlex.join(args)


def validate(config: BenchmarkConfig) -> dict:
    """Check everything that can be checked before any work; returns ``{algo: resolved settings}``.

    Raises ``ValueError`` (a `HyperparamError` for a hyper-parameter file) naming the option.
    """
    from ...control import TrajectoryOptimizer, make_controller
    from ...envs.registry import fluidroll_spec
    from ...train.training import ALGOS

    fluidroll_spec(config.env)
    if not config.algos:
        raise ValueError("--algos: name at least one algorithm")
    unknown = [a for a in config.algos if split_algo(a)[0] not in ALGOS or a.endswith(PRESET_SEPARATOR)]
    if unknown or len(set(config.algos)) != len(config.algos):
        raise HyperparamError(f"--algos {' '.join(config.algos)}: each once, among {', '.join(ALGOS)} (optionally "
                              "with a preset: <algo>@<preset>)")
    for name in ("seeds", "eval_points"):
        if getattr(config, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(config, name)}")
    config.test_seeds()
    config.selection_seeds()
    if config.eval_episodes < 1:
        raise ValueError(f"--eval-episodes must be at least 1, got {config.eval_episodes}")
    if config.bootstrap_reps < 100:
        raise ValueError(f"--bootstrap-reps must be at least 100, got {config.bootstrap_reps}")
    reference = make_controller(config.reference)
    if not isinstance(reference, TrajectoryOptimizer):
        raise ValueError(f"--reference must be a best-plan spec, got {config.reference!r}")
    if any(not isinstance(w, str) for w in reference.warm_starts):
        raise ValueError("--reference: warm starts must be named (pd, const:best, random, zero)")
    for spec in config.controllers:
        make_controller(spec)
    return {algo: resolved_algorithm(config, algo) for algo in config.algos}


def cells(config: BenchmarkConfig) -> list[Cell]:
    """The grid's cells in the order they are handed out: the references, then the runs seed by seed."""
    from ...control import make_controller

    reference = make_controller(config.reference)
    out = [Cell("reference", warm_start=name) for name in reference.restart_names]
    out += [Cell("train", algo=algo, seed=seed) for seed in range(config.seeds) for algo in config.algos]
    return out
