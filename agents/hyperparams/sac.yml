# SAC hyper-parameters per env id, in rl-baselines3-zoo's format.
# Used by `python train.py --algo sac` and by `python -m rl_zoo3.train --algo sac -conf agents/hyperparams/sac.yml`.

# Written by hand; the sweep sac-FluidRoll-v0-100k (docs/sweeps.md, 10 trials of 100,000 steps capped at
# 300 CPU s, this entry enqueued as trial 0) found nothing better: this entry was its best trial (7.689 m).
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
  policy_kwargs: "dict(net_arch=[64, 64])"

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
  policy_kwargs: "dict(net_arch=[64, 64])"

# The terrain tasks (get out of a well; over a hill to a goal): episodes of up to 500 steps, a
# long discount so that the swings that build up energy pay. The pit is learned (every episode
# escaped) by about 175,000 steps on training seed 1,000,001.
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
  policy_kwargs: "dict(net_arch=[64, 64])"
