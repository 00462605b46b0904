# PPO as a bounded correction to `pd` (on an env that observes its sensors: `pd` on the particle
# filter's estimate), observing the sensors, pd's command and the estimate (fluidroll_env/control/residual.py).
# The policy starts as pd exactly (zero correction).
# python train.py --algo ppo --env FluidRollPrototype-v0 -conf agents/hyperparams/residual/ppo.yml
# Written by hand; not swept (its envs run a particle filter per robot, the slowest to train of the files).
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: !!float 1e5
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
  policy_kwargs: "dict(residual='pd', residual_scale=0.3, net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-1.0)"

# Any other task: a correction to its pd. Written by hand; the sweeps ppo-residual-FluidRoll-v0-500k and
# ppo-residual-FluidRollSpeed-v0-500k (docs/sweeps.md, two trials each) kept it: 7.855 m against 7.862 m with a
# discount of 0.995 on the distance task (short of the 0.01 m asked), 488.108 against 488.070 with 0.98 on speed.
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
  policy_kwargs: "dict(residual='pd', residual_scale=0.3, net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
