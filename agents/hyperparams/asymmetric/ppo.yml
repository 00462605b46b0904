# PPO with a privileged (asymmetric) critic: the actor sees what the robot has, the critic also the
# true state, the episode's physics and hardware and the delay line (fluidroll_env/envs/privileged.py).
# python train.py --algo ppo --env FluidRollPrototype-v0 -conf agents/hyperparams/asymmetric/ppo.yml
# Written by hand with a discount of 0.99; the sweep ppo-asymmetric-FluidRollPrototype-v0-2M (docs/sweeps.md, two
# trials of 2M steps) chose 0.995: 6.599 m on the sweep's episodes, against 6.582 m with 0.99.
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'AsymmetricMlpPolicy'
  frame_stack: 4
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-0.5)"

# Any other task: the shipped PPO settings of FluidRoll-v0 with the privileged critic; not swept with it.
default:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'AsymmetricMlpPolicy'
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-0.5)"
