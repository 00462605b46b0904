# Best trial of the sweep ppo-FluidRoll-v0-gamma-2M: trial 1, mean return 7.9051 m
# (20 deterministic episodes after 2,000,000 steps; 3 of 3 trials complete).
# Paste into agents/hyperparams/ppo.yml in place of its FluidRoll-v0 entry.
FluidRoll-v0:
  n_envs: 16
  n_timesteps: 2000000
  policy: 'MlpPolicy'
  batch_size: 512
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.995
  learning_rate: 0.0003
  max_grad_norm: 0.5
  n_epochs: 10
  n_steps: 256
  use_sde: false
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
