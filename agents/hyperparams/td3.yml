# TD3 hyper-parameters per env id, in rl-baselines3-zoo's format.

# Written by hand; the sweep td3-FluidRoll-v0-100k (docs/sweeps.md, two trials of 100,000 steps) kept it, and shows
# that it does not learn: with mini-batches of 256 (the entry) and of 512, every evaluation drives at the torque
# bound, the distance of const:0.4 (2.034 m on the sweep's episodes).
FluidRoll-v0:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.005
  train_freq: 4
  gradient_steps: 4
  noise_type: 'normal'
  noise_std: 0.2
  policy_kwargs: "dict(net_arch=[64, 64])"
