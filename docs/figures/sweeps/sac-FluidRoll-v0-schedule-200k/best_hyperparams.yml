# Best trial of the sweep sac-FluidRoll-v0-schedule-200k: trial 0, mean return 7.9040 m
# (20 deterministic episodes after 1200 CPU seconds of training, 200,000 steps; 3 of 3 trials complete).
# Paste into agents/hyperparams/sac.yml in place of its FluidRoll-v0 entry.
FluidRoll-v0:
  n_envs: 4
  n_timesteps: 200000
  policy: 'MlpPolicy'
  batch_size: 512
  buffer_size: 200000
  ent_coef: 'auto'
  gamma: 0.99
  gradient_steps: 4
  learning_rate: 0.001
  learning_starts: 2000
  target_entropy: -8.0
  tau: 0.01
  train_freq: 4
  use_sde: false
  policy_kwargs: "dict(net_arch=[64, 64])"
