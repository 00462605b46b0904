# Best trial of the sweep ppo-teacher-FluidRollPrototype-v0-1M: trial 0, mean return 6.6214 m
# (20 deterministic episodes after 1,000,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/ppo.yml in place of its FluidRollPrototype-v0 entry.
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: 1000000
  policy: 'TeacherMlpPolicy'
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-0.5)"
