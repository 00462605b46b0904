# The privileged teacher of teacher-student distillation (fluidroll_env/train/distill.py): PPO whose
# actor and critic read the sensors and the true state, the episode's physics and hardware and the
# delay line, under the prototype's motor, latency, sensors and randomisation. Not a robot's controller.
# Written by hand; the sweep ppo-teacher-FluidRollPrototype-v0-1M (docs/sweeps.md, two trials of 1M steps) kept
# it: 6.621 m on the sweep's episodes, against 6.607 m with a discount of 0.995.
# python train.py --algo ppo --env FluidRollPrototype-v0 -conf agents/hyperparams/teacher/ppo.yml
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'TeacherMlpPolicy'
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-0.5)"
