# Best trial of the sweep ppo-FluidRollSpeed-v0-6M: trial 0, mean return 488.1663 m
# (20 deterministic episodes after 6,000,000 steps; 4 of 4 trials complete).
# Paste into agents/hyperparams/ppo.yml in place of its FluidRollSpeed-v0 entry.
FluidRollSpeed-v0:
  n_envs: 32
  n_timesteps: 6000000
  policy: 'MlpPolicy'
  batch_size: 1024
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.98
  learning_rate: 'lin_3e-4'
  max_grad_norm: 0.5
  n_epochs: 10
  n_steps: 512
  target_kl: 0.03
  use_sde: false
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.0)"
