# SAC hyper-parameters per env id, in rl-baselines3-zoo's format.
# Used by `python train.py --algo sac` and by `python -m rl_zoo3.train --algo sac -conf agents/hyperparams/sac.yml`.

# Chosen by sweeps (docs/sweeps.md), each with its adoption rule set before it ran: sac-FluidRoll-v0-100k (10 trials,
# the hand-written entry best at 7.689 m); sac-FluidRoll-v0-entropy (target entropy -1, -2, -4, -8, -16 at 100,000
# steps: -8 rolls 7.858 m; the default target keeps the squashed policy off the torque bound, where the distance
# task wants it); sac-FluidRoll-v0-200k (with -8: 200,000 steps and batches of 512, 7.904 m).
# sac-FluidRoll-v0-schedule-200k kept it: a linearly decaying learning rate 7.898 m, the discount 0.995 7.895 m.
FluidRoll-v0:
  n_envs: 4
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 512
  learning_starts: 2000
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 4
  ent_coef: 'auto'
  target_entropy: -8.0
  policy_kwargs: "dict(net_arch=[64, 64])"

# Hand-written; the sweep sac-FluidRollSpeed-v0-entropy (docs/sweeps.md) chose its target entropy of -8 over the
# default -1 (486.52 against 484.52 on the sweep's episodes, where pd returns 488.22: not benchmarked further).
FluidRollSpeed-v0:
  n_envs: 4
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 4
  ent_coef: 'auto'
  target_entropy: -8.0
  policy_kwargs: "dict(net_arch=[64, 64])"

# The terrain tasks (get out of a well; over a hill to a goal): episodes of up to 500 steps, a
# long discount so that the swings that build up energy pay. The pit is learned (every episode
# escaped) by about 175,000 steps on training seed 1,000,001. Written by hand; the sweep sac-FluidRollPit-v0-300k
# (docs/sweeps.md, two trials of 300,000 steps) kept SB3's target entropy of -1: 2.468 on the sweep's episodes,
# against 2.196 with the distance task's -8.
FluidRollPit-v0:
  n_envs: 4
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.995
  tau: 0.01
  train_freq: 4
  gradient_steps: 4
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"

# The hill needs longer than the pit: 160,000 steps were not enough to learn it (training seed 1e6).
# Written by hand with SB3's target entropy of -1; the sweep sac-FluidRollHill-v0-500k (docs/sweeps.md, two trials of
# 500,000 steps) chose -8, the distance task's: 3.891 on the sweep's episodes, against 3.499 with -1.
FluidRollHill-v0:
  n_envs: 4
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.995
  tau: 0.01
  train_freq: 4
  gradient_steps: 4
  ent_coef: 'auto'
  target_entropy: -8.0
  policy_kwargs: "dict(net_arch=[64, 64])"
