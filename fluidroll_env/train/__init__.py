"""Training Stable-Baselines3 agents on FluidRoll: runs, callbacks, hyper-parameter files, sweeps.

* `training`: one run in rl-baselines3-zoo's layout (``python train.py``);
* `callbacks`: progress, physical diagnostics, periodic evaluation, checkpoints;
* `hyperparams`: the zoo-format files ``agents/hyperparams/<algo>.yml`` and ``key:value`` flags;
* `search_spaces`, `sweeps`, `sweep_report`, `storage`: hyper-parameter sweeps with Optuna
  (``python train.py --optimize``), on one machine or many.

Importing a module here imports Stable-Baselines3 only where it needs it.
"""
