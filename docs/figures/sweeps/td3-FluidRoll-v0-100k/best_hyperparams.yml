# Best trial of the sweep td3-FluidRoll-v0-100k: trial 0, mean return 2.0341 m
# (20 deterministic episodes after 100,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/td3.yml in place of its FluidRoll-v0 entry.
FluidRoll-v0:
  n_envs: 4
  n_timesteps: 100000
  policy: 'MlpPolicy'
  batch_size: 256
  buffer_size: 200000
  gamma: 0.99
  gradient_steps: 4
  learning_rate: 0.001
  learning_starts: 2000
  noise_std: 0.2
  noise_type: 'normal'
  tau: 0.005
  train_freq: 4
  policy_kwargs: "dict(net_arch=[64, 64])"
