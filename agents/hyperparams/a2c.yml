# A2C hyper-parameters per env id, in rl-baselines3-zoo's format.

# Written by hand with rollouts of 16 steps; the sweep a2c-FluidRoll-v0-1M (docs/sweeps.md, two trials of
# 1M steps) chose rollouts of 64 steps: 7.747 m on the sweep's episodes, against 7.686 m with 16.
FluidRoll-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 64
  learning_rate: !!float 7e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
