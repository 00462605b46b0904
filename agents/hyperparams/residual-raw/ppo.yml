# PPO as a bounded correction to `pd-raw` (pd on the raw sensors: no particle filter at run time),
# observing the sensors and pd-raw's command (fluidroll_env/control/residual.py).
# The policy starts as pd-raw exactly (zero correction). Written by hand; the sweep
# ppo-residual-raw-FluidRollPrototype-v0-500k (docs/sweeps.md, two trials of 500k steps) kept it: 6.448 m on the
# sweep's episodes, against 6.440 m with a discount of 0.995.
# python train.py --algo ppo --env FluidRollPrototype-v0 -conf agents/hyperparams/residual-raw/ppo.yml
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: !!float 5e5
  policy: 'AsymmetricResidualMlpPolicy'
  frame_stack: 2
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(residual='pd-raw', residual_scale=0.3, net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-1.0)"

# Any other task: a correction to its pd-raw (tasks that observe their sensors). The prototype entry's settings
# with the plain critic; not swept.
default:
  n_envs: 16
  n_timesteps: !!float 5e5
  policy: 'ResidualMlpPolicy'
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(residual='pd-raw', residual_scale=0.3, net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
