# CrossQ (sb3-contrib: batch-normalised critics, no target networks) hyper-parameters per env id, in
# rl-baselines3-zoo's format. Used by `python train.py --algo crossq` and by
# `python -m rl_zoo3.train --algo crossq -conf agents/hyperparams/crossq.yml`.

# SAC's FluidRoll-v0 settings before its entropy sweep (100,000 steps), with CrossQ's own policy
# delay of 3 and critics of 256-256 (CrossQ's paper widens them; 1024-1024 is its default, too slow
# on 2 cores). The sweep crossq-FluidRoll-v0-entropy (docs/sweeps.md) kept the target entropy of -1:
# 1.258 m on the sweep's episodes against 0.788 m with SAC's -8; neither rolls far in 100,000 steps.
FluidRoll-v0:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  train_freq: 4
  gradient_steps: 4
  ent_coef: 'auto'
  policy_delay: 3
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], qf=[256, 256]))"
