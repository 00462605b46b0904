# Best trial of the sweep ppo-FluidRoll-v0-fast-30cpus: trial 2, mean return 7.3930 m
# (10 deterministic episodes after 30 CPU seconds of training, 930,560 steps; 6 of 8 trials complete).
# Paste into agents/hyperparams/ppo.yml in place of its FluidRoll-v0@fast entry.
FluidRoll-v0@fast:
  n_envs: 256
  n_timesteps: 1000000
  policy: 'MlpPolicy'
  batch_size: 4096
  clip_range: 0.2
  ent_coef: 1.0e-08
  gae_lambda: 0.95
  gamma: 0.99
  learning_rate: 0.001
  max_grad_norm: 0.5
  n_epochs: 5
  n_steps: 32
  use_sde: false
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-0.5)"
