# Best trial of the sweep a2c-FluidRoll-v0-1M: trial 1, mean return 7.7470 m
# (20 deterministic episodes after 1,000,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/a2c.yml in place of its FluidRoll-v0 entry.
FluidRoll-v0:
  n_envs: 16
  n_timesteps: 1000000
  policy: 'MlpPolicy'
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.99
  learning_rate: 0.0007
  max_grad_norm: 0.5
  n_steps: 64
  normalize_advantage: false
  use_rms_prop: true
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
