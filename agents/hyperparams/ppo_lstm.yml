# RecurrentPPO (sb3-contrib) hyper-parameters per env id, in rl-baselines3-zoo's format ("ppo_lstm").
# Used by `python train.py --algo ppo_lstm` and by `python -m rl_zoo3.train --algo ppo_lstm -conf agents/hyperparams/ppo_lstm.yml`.

# The prototype: an LSTM of 64 units in front of each of the actor and the critic carries what the sensors
# do not show at once (rates, the pending commands of the latency, the episode's physics). A check run reached
# a mean evaluation return of 6.5 m after 200 000 steps; it trains at about 400 steps/s on two cores.
# Written by hand; not swept (a trial of its 1M steps would take over an hour of the LSTM's updates on two cores).
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), log_std_init=-0.5)"

# The distance task with the same LSTM: written by hand, not swept (as above).
FluidRoll-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), log_std_init=-0.5)"
