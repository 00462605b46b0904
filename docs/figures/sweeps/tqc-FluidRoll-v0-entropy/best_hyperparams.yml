# Best trial of the sweep tqc-FluidRoll-v0-entropy: trial 0, mean return 7.2202 m
# (20 deterministic episodes after 1500 CPU seconds of training, 100,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/tqc.yml in place of its FluidRoll-v0 entry.
FluidRoll-v0:
  n_envs: 4
  n_timesteps: 100000
  policy: 'MlpPolicy'
  batch_size: 256
  buffer_size: 200000
  ent_coef: 'auto'
  gamma: 0.99
  gradient_steps: 4
  learning_rate: 0.001
  learning_starts: 2000
  target_entropy: -1
  tau: 0.01
  top_quantiles_to_drop_per_net: 2
  train_freq: 4
  use_sde: false
  policy_kwargs: "dict(net_arch=[64,64])"
