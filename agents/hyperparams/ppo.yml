# PPO hyper-parameters per env id, in rl-baselines3-zoo's format.
# Used by `python train.py --algo ppo` and by `python -m rl_zoo3.train --algo ppo -conf agents/hyperparams/ppo.yml`.

# Written by hand and tried on a few seeds; the sweep ppo-FluidRoll-v0-1M (docs/sweeps.md, 12 trials of 1M steps,
# this entry enqueued as trial 0) found nothing better by the 0.01 m it asks (its best, a linearly decaying learning
# rate, gained 3 mm). The sweep ppo-FluidRoll-v0-2M chose its length: 2M steps, 0.020 m above 1M on the sweep's
# episodes. The sweep ppo-FluidRoll-v0-gamma-2M chose its discount: 0.995 rolls 7.9051 m on the sweep's episodes,
# 0.013 m above 0.99 (7.8920 m; 0.999: 7.8406 m). The best final score (docs/benchmark.md).
FluidRoll-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

# The `fast95` preset (`train.py --preset fast95`): the quickest to a normalised score of 0.95 in wall-clock time.
# The distance entry as it was before its discount sweep (gamma 0.99) and at the 1M steps it had before the sweep
# ppo-FluidRoll-v0-2M: over 10 seeds it reaches 0.95 in a median 29.3 s on 2 cores, 10 of 10 seeds, where the
# `fast` preset gets 6 of 10 there (docs/benchmark.md); in the sweep ppo-FluidRoll-v0-gamma-2M its discount of
# 0.99 led 0.995 and 0.999 after 500,000 steps (7.8630 m against 7.8378 m and 7.5358 m).
FluidRoll-v0@fast95:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

# The `fast` preset (`train.py --preset fast`): 64 envs of the native vector env, rollouts of 4,096 steps in four
# mini-batches of 1,024, 5 epochs, a learning rate of 1.95e-3, for the wall-clock regime. Chosen by the sweep
# ppo-FluidRoll-v0-25cpus (docs/sweeps.md): its best of 24 trials after 25 CPU seconds of training each (7.846 m on
# the sweep's episodes; 512,064 steps in those 25 s, the 16-env entry above 7.0-7.7 m in the same budget). Over 10
# seeds it reaches a score of 0.9 in a median 10.4 s (the entry 19.6 s), 0.95 on 6 of 10 (docs/benchmark.md).
FluidRoll-v0@fast:
  n_envs: 64
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  learning_rate: 0.0019519035839847666
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: false
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

# The distance task on ±10 % randomised physics (masses, viscosity, screw efficiency): the distance entry's
# settings at 1M steps, with its discount as it was (0.99). The sweep ppo-FluidRollRandom-v0-2M (docs/sweeps.md,
# two trials of 2M steps) kept them: 7.705 m on the sweep's episodes at 1M steps, 7.678 m at 2M, 7.654 m with
# hidden layers of 128.
FluidRollRandom-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

# Reach a goal 2-10 m away and stop there: longer rollouts, a decaying learning rate and a KL
# limit keep the policy from unlearning how to stop once it has found it. Written by hand; the sweep
# ppo-FluidRollGoal-v0-3M (docs/sweeps.md, four trials of 3M steps) kept it: 16.506 on the sweep's
# episodes, against 16.524 with a discount of 0.995 (short of the 1.0 it asked), 16.478 with layers
# of 128 and 16.456 with both.
FluidRollGoal-v0:
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 1024
  n_epochs: 10
  learning_rate: lin_3e-4
  target_kl: 0.03
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

# Hold a target speed that changes once: the stable settings of the goal task, with a shorter
# horizon (the reward is immediate), less exploration noise and twice the envs. Written by hand and
# tried on single training seeds; the sweep ppo-FluidRollSpeed-v0-6M (docs/sweeps.md, four trials of
# 6M steps) kept it: 488.17 on the sweep's episodes, against 488.06 with a discount of 0.99, 487.91
# with layers of 128 and 487.49 with both (pd 488.22 there). Over 5 seeds it ties pd (docs/benchmark.md).
FluidRollSpeed-v0:
  n_envs: 32
  n_timesteps: !!float 6e6
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 1024
  n_epochs: 10
  learning_rate: lin_3e-4
  target_kl: 0.03
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"

# Get out of a well too steep to climb: the robot must learn to pump (rock in time with its
# motion). A long discount spans the swings that build up the energy; the climb reward pays each
# new record of amplitude. Written by hand with a discount of 0.995 (a horizon of about 4 s); the
# sweep ppo-FluidRollPit-v0-2M (docs/sweeps.md, three trials of 2M steps) chose 0.999 (a horizon
# longer than the 10 s episode): 2.752 on the sweep's episodes, against 2.646 with 0.995 and 2.593 with 0.99.
FluidRollPit-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 1024
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.999
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

# Over a hill too steep to climb slowly, to a goal beyond it; the hill is drawn per episode, and
# the observation shows the ground from 1 m behind to 2 m ahead. Still learning at 600,000 steps
# (40 % of episodes reach the goal, training seed 1,000,000). Written by hand (SB3's default policy:
# log_std_init 0); the sweep ppo-FluidRollHill-v0-2M (docs/sweeps.md, three trials of 2M steps) kept it:
# 3.780 on the sweep's episodes, against 2.147 with log_std_init -0.5 and 3.565 with a discount of 0.99.
FluidRollHill-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 1024
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0

# The prototype (DC motor, 15-35 ms latency, sensors, ±10 % physics): the distance task's settings, and
# the last 4 sensor observations side by side, so that the policy sees rates and its pending commands. Written by
# hand; the sweep ppo-FluidRollPrototype-v0-2M (docs/sweeps.md, two trials of 2M steps) kept it: 6.554 m on the
# sweep's episodes, against 6.454 m with hidden layers of 128.
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  frame_stack: 4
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
