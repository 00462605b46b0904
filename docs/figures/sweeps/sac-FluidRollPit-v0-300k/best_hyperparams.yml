# Best trial of the sweep sac-FluidRollPit-v0-300k: trial 0, mean return 2.4684 m
# (20 deterministic episodes after 300,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/sac.yml in place of its FluidRollPit-v0 entry.
FluidRollPit-v0:
  n_envs: 4
  n_timesteps: 300000
  policy: 'MlpPolicy'
  batch_size: 256
  buffer_size: 300000
  ent_coef: 'auto'
  gamma: 0.995
  gradient_steps: 4
  learning_rate: 0.001
  learning_starts: 5000
  target_entropy: -1.0
  tau: 0.01
  train_freq: 4
  use_sde: false
  policy_kwargs: "dict(net_arch=[64, 64])"
