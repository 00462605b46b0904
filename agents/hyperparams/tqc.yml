# TQC (sb3-contrib: truncated quantile critics) hyper-parameters per env id, in rl-baselines3-zoo's format.
# Used by `python train.py --algo tqc` and by `python -m rl_zoo3.train --algo tqc -conf agents/hyperparams/tqc.yml`.

# SAC's FluidRoll-v0 settings before its entropy sweep (100,000 steps), with TQC's 2 critics of 25
# quantiles and its default of 2 dropped quantiles per critic. The sweep tqc-FluidRoll-v0-entropy
# (docs/sweeps.md) kept the target entropy of -1: 7.220 m on the sweep's episodes against 6.877 m
# with SAC's -8.
FluidRoll-v0:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 4
  ent_coef: 'auto'
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[64, 64])"
