"""The privileged (asymmetric) critic for RecurrentPPO (sb3-contrib): ``policy: AsymmetricMlpLstmPolicy``.

`AsymmetricLstmPolicy` is sb3-contrib's recurrent actor-critic with two feature extractors and
two LSTMs: the actor's LSTM reads the ``"actor"`` part of the privileged observation
(`fluidroll_env.envs.privileged`) only, the critic's LSTM (or, with ``enable_critic_lstm=False``,
its linear layer) reads the ``"actor"`` and ``"critic"`` parts side by side. Nothing is shared.
"""

from __future__ import annotations

from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from torch import nn

from ..envs.privileged import ACTOR, CRITIC
from .policies import PartsExtractor, check_dict_space

__all__ = ["AsymmetricLstmPolicy", "RECURRENT_POLICIES"]


class AsymmetricLstmPolicy(RecurrentActorCriticPolicy):
    """RecurrentPPO's policy with the actor on the ``"actor"`` part and the critic on both parts."""

    def __init__(self, observation_space, action_space, lr_schedule, *args, **kwargs):
        check_dict_space(observation_space, type(self).__name__)
        if kwargs.get("shared_lstm"):
            raise ValueError("AsymmetricMlpLstmPolicy cannot share the LSTM: the critic's reads the privileged part")
        kwargs.update(features_extractor_class=PartsExtractor, features_extractor_kwargs={"keys": (ACTOR,)},
                      share_features_extractor=False)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)
        # The critic's side, rebuilt on the critic's features (the base class sized it for the actor's).
        self.vf_features_extractor = PartsExtractor(observation_space, (ACTOR, CRITIC))
        width = self.vf_features_extractor.features_dim
        hidden, layers = self.lstm_hidden_state_shape[2], self.lstm_hidden_state_shape[0]
        if self.enable_critic_lstm:
            self.lstm_critic = nn.LSTM(width, hidden, num_layers=layers, **self.lstm_kwargs)
        else:
            self.critic = nn.Linear(width, hidden)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)


RECURRENT_POLICIES = {"AsymmetricMlpLstmPolicy": AsymmetricLstmPolicy}
"""The names of these policies in a hyper-parameter file's ``policy``."""
