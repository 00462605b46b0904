# Best trial of the sweep crossq-FluidRoll-v0-entropy: trial 0, mean return 1.2581 m
# (20 deterministic episodes after 1500 CPU seconds of training, 100,000 steps; 2 of 2 trials complete).
# Paste into agents/hyperparams/crossq.yml in place of its FluidRoll-v0 entry.
FluidRoll-v0:
  n_envs: 4
  n_timesteps: 100000
  policy: 'MlpPolicy'
  batch_size: 256
  buffer_size: 200000
  ent_coef: 'auto'
  gamma: 0.99
  gradient_steps: 4
  learning_rate: 0.001
  learning_starts: 2000
  policy_delay: 3
  target_entropy: -1
  train_freq: 4
  policy_kwargs: "dict(net_arch=dict(pi=[64,64],qf=[256,256]))"
