"""Stable-Baselines3 policies for FluidRoll: a privileged (asymmetric) critic, and residual corrections.

* `AsymmetricActorCriticPolicy` (``policy: AsymmetricMlpPolicy`` in a hyper-parameter file) reads
  the ``Dict`` observation of `fluidroll_env.envs.privileged`: its actor sees the ``"actor"`` part
  only (what the robot has), its critic the ``"actor"`` and ``"critic"`` parts side by side (the
  true state, the episode's physics and hardware, the delay line). Two feature extractors and two
  networks, nothing shared, so no gradient and no value of the privileged part reaches the actor.
* `ResidualActorCriticPolicy` (``ResidualMlpPolicy``) is PPO's MLP policy whose action is a
  correction to a classical controller's (`fluidroll_env.control.residual`); its output layer
  starts at zero, so the deterministic policy starts as the classical controller exactly. Its
  keyword arguments ``residual`` (the controller spec, e.g. ``"pd-raw"``) and ``residual_scale``
  (the largest correction, as a fraction of the full command) are saved in the model file, so the
  model alone says what it needs at run time.
* `AsymmetricResidualPolicy` (``AsymmetricResidualMlpPolicy``) is both.
* `TeacherActorCriticPolicy` (``TeacherMlpPolicy``) reads everything, actor included: the privileged
  teacher of `fluidroll_env.train.distill`, never shipped as a controller.

The recurrent (RecurrentPPO) counterpart is `fluidroll_env.control.recurrent_policies`.
"""

from __future__ import annotations

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from ..envs.privileged import ACTOR, CRITIC

__all__ = ["PartsExtractor", "AsymmetricMlpExtractor", "AsymmetricActorCriticPolicy", "ResidualActorCriticPolicy",
           "AsymmetricResidualPolicy", "TeacherActorCriticPolicy", "POLICIES", "check_dict_space", "zero_output"]


def check_dict_space(space, who: str) -> None:
    """Raise ``ValueError`` unless ``space`` is the ``Dict`` of `fluidroll_env.envs.privileged` (actor, critic)."""
    if not isinstance(space, spaces.Dict) or set(space.spaces) != {ACTOR, CRITIC}:
        raise ValueError(f"{who} needs a Dict observation with parts {ACTOR!r} and {CRITIC!r} (the privileged "
                         f"observation: hyper-parameter privileged_critic: true, or PrivilegedVecEnv); got {space}")


class PartsExtractor(BaseFeaturesExtractor):
    """The named parts of a ``Dict`` observation, each flattened, side by side (in the order of ``keys``)."""

    def __init__(self, observation_space: spaces.Dict, keys: tuple[str, ...] = (ACTOR,)):
        dims = [get_flattened_obs_dim(observation_space[k]) for k in keys]
        super().__init__(observation_space, int(sum(dims)))
        self.keys = tuple(keys)
        self.flatten = nn.Flatten()

    def forward(self, observations: dict) -> th.Tensor:
        return th.cat([self.flatten(observations[k]) for k in self.keys], dim=1)


def _mlp(sizes: list[int], input_dim: int, activation_fn) -> tuple[nn.Sequential, int]:
    layers, last = [], input_dim
    for size in sizes:
        layers += [nn.Linear(last, size), activation_fn()]
        last = size
    return nn.Sequential(*layers), last


class AsymmetricMlpExtractor(nn.Module):
    """SB3's ``MlpExtractor`` with an input of its own for each network: ``pi`` on the actor's features
    (``actor_dim`` entries), ``vf`` on the critic's (``critic_dim``)."""

    def __init__(self, actor_dim: int, critic_dim: int, net_arch, activation_fn, device="auto"):
        super().__init__()
        arch = net_arch if isinstance(net_arch, dict) else {"pi": list(net_arch or []), "vf": list(net_arch or [])}
        self.policy_net, self.latent_dim_pi = _mlp(list(arch.get("pi", [])), actor_dim, activation_fn)
        self.value_net, self.latent_dim_vf = _mlp(list(arch.get("vf", [])), critic_dim, activation_fn)

    def forward(self, features: tuple[th.Tensor, th.Tensor]) -> tuple[th.Tensor, th.Tensor]:
        actor, critic = features
        return self.forward_actor(actor), self.forward_critic(critic)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class AsymmetricActorCriticPolicy(ActorCriticPolicy):
    """Actor on the ``"actor"`` part of the observation, critic on both parts (an asymmetric actor-critic).

    Takes the keyword arguments of SB3's ``ActorCriticPolicy`` (``net_arch``, ``activation_fn``,
    ``log_std_init`` ...); the feature extractors are its own (`PartsExtractor`), never shared.
    """

    actor_keys: tuple[str, ...] = (ACTOR,)
    """The parts of the observation the actor reads."""

    def __init__(self, observation_space, action_space, lr_schedule, *args, **kwargs):
        check_dict_space(observation_space, type(self).__name__)
        kwargs.update(features_extractor_class=PartsExtractor, features_extractor_kwargs={"keys": self.actor_keys},
                      share_features_extractor=False)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build(self, lr_schedule) -> None:
        self.vf_features_extractor = PartsExtractor(self.observation_space, (ACTOR, CRITIC))
        super()._build(lr_schedule)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = AsymmetricMlpExtractor(self.pi_features_extractor.features_dim,
                                                    self.vf_features_extractor.features_dim, self.net_arch,
                                                    self.activation_fn, self.device)


def zero_output(policy) -> None:
    """Set the weights and bias of ``policy.action_net`` (the Gaussian's mean) to zero: the mean action is 0."""
    with th.no_grad():
        policy.action_net.weight.zero_()
        policy.action_net.bias.zero_()


class _Residual:
    """The residual part: ``residual`` and ``residual_scale`` recorded, the mean action starting at zero."""

    def __init__(self, *args, residual: str = "pd-raw", residual_scale: float = 0.25, **kwargs):
        from .residual import check_residual

        check_residual(residual, residual_scale)
        super().__init__(*args, **kwargs)
        self.residual = residual
        self.residual_scale = float(residual_scale)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        zero_output(self)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(residual=self.residual, residual_scale=self.residual_scale)
        return data


class ResidualActorCriticPolicy(_Residual, ActorCriticPolicy):
    """PPO's MLP policy acting as a bounded correction to the classical controller ``residual`` (a spec).

    The env's action is clip(u_base + ``residual_scale`` · clip(a, −1, 1), −1, 1); the mean of a
    starts at exactly 0 (`zero_output`).
    """


class AsymmetricResidualPolicy(_Residual, AsymmetricActorCriticPolicy):
    """`ResidualActorCriticPolicy` with the privileged critic of `AsymmetricActorCriticPolicy`."""


class TeacherActorCriticPolicy(AsymmetricActorCriticPolicy):
    """A privileged teacher: actor and critic both read both parts (the sensors and the true state, physics,
    hardware and delay line). Never a robot's controller: `fluidroll_env.train.distill` distils it into a
    student that reads the sensors only."""

    actor_keys = (ACTOR, CRITIC)


POLICIES = {"AsymmetricMlpPolicy": AsymmetricActorCriticPolicy, "ResidualMlpPolicy": ResidualActorCriticPolicy,
            "AsymmetricResidualMlpPolicy": AsymmetricResidualPolicy, "TeacherMlpPolicy": TeacherActorCriticPolicy}
"""The names of these policies in a hyper-parameter file's ``policy``."""
