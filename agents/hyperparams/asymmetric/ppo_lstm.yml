# RecurrentPPO with a privileged (asymmetric) critic: the actor's LSTM reads what the robot has, the
# critic's LSTM also the true state, the episode's physics and hardware and the delay line.
# python train.py --algo ppo_lstm --env FluidRollPrototype-v0 -conf agents/hyperparams/asymmetric/ppo_lstm.yml
# Written by hand; not swept (a trial of its 1M steps would take over an hour on two cores).
FluidRollPrototype-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'AsymmetricMlpLstmPolicy'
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

# Any other task: the same settings; not swept.
default:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'AsymmetricMlpLstmPolicy'
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), log_std_init=-0.5)"
