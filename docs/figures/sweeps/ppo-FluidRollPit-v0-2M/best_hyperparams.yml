# Best trial of the sweep ppo-FluidRollPit-v0-2M: trial 2, mean return 2.7518 m
# (20 deterministic episodes after 2,000,000 steps; 3 of 3 trials complete).
# Paste into agents/hyperparams/ppo.yml in place of its FluidRollPit-v0 entry.
FluidRollPit-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: 'MlpPolicy'
  batch_size: 1024
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.999
  learning_rate: 0.0003
  max_grad_norm: 0.5
  n_epochs: 10
  n_steps: 512
  use_sde: false
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
