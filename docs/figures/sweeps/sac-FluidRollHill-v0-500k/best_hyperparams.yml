# Best trial of the sweep sac-FluidRollHill-v0-500k: trial 1, mean return 3.8908 m
# (20 deterministic episodes after 500,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/sac.yml in place of its FluidRollHill-v0 entry.
FluidRollHill-v0:
  n_envs: 4
  n_timesteps: 500000
  policy: 'MlpPolicy'
  batch_size: 256
  buffer_size: 300000
  ent_coef: 'auto'
  gamma: 0.995
  gradient_steps: 4
  learning_rate: 0.001
  learning_starts: 5000
  target_entropy: -8.0
  tau: 0.01
  train_freq: 4
  use_sde: false
  policy_kwargs: "dict(net_arch=[64, 64])"
