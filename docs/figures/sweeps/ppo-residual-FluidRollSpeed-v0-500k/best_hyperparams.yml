# Best trial of the sweep ppo-residual-FluidRollSpeed-v0-500k: trial 0, mean return 488.1084 m
# (20 deterministic episodes after 500,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/ppo.yml in place of its FluidRollSpeed-v0 entry.
FluidRollSpeed-v0:
  n_envs: 16
  n_timesteps: 500000
  policy: 'ResidualMlpPolicy'
  batch_size: 512
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.99
  learning_rate: 0.0003
  max_grad_norm: 0.5
  n_epochs: 10
  n_steps: 256
  use_sde: false
  vf_coef: 0.5
  policy_kwargs: "dict(residual='pd', residual_scale=0.3, net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
