# Best trial of the sweep ppo-FluidRoll-v0-25cpus: trial 11, mean return 7.8457 m
# (20 deterministic episodes after 25 CPU seconds of training, 512,064 steps; 10 of 24 trials complete).
# Paste into agents/hyperparams/ppo.yml in place of its FluidRoll-v0 entry.
FluidRoll-v0:
  n_envs: 64
  n_timesteps: 1000000
  policy: 'MlpPolicy'
  batch_size: 1024
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.99
  learning_rate: 0.0019519035839847666
  max_grad_norm: 0.5
  n_epochs: 5
  n_steps: 64
  use_sde: false
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
