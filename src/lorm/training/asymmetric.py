"""Asymmetric actor-critic for Stable-Baselines3: the action network reads the first ``actor_dim``
observation entries (what the robot measures, :mod:`lorm.envs.robot_obs`), the value network reads
the whole observation (the actor's part and the privileged state behind it).

SB3 has no switch for this (its maintainers suggest a custom policy); here the features extractor
stays SB3's flatten (the whole, normalised observation) and only the MLP extractor differs: its
policy branch slices the actor's columns, its value branch takes everything. Everything else
(the Gaussian, ``predict``, saving and loading) is SB3's own ``ActorCriticPolicy``, so a saved
model loads with ``PPO.load`` wherever lorm is importable. An export keeps the actor path alone:
``mlp_extractor.policy_net`` on the first ``actor_dim`` inputs, then ``action_net``.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn


def _mlp(in_dim: int, layers: list[int], activation: type[nn.Module]) -> nn.Sequential:
    modules: list[nn.Module] = []
    for width in layers:
        modules += [nn.Linear(in_dim, width), activation()]
        in_dim = width
    return nn.Sequential(*modules)


class AsymmetricMlpExtractor(nn.Module):
    """SB3's ``MlpExtractor`` contract (``latent_dim_pi``, ``latent_dim_vf``, ``forward``,
    ``forward_actor``, ``forward_critic``) with the policy branch on ``features[:, :actor_dim]``."""

    def __init__(self, feature_dim: int, actor_dim: int, net_arch, activation_fn: type[nn.Module]):
        super().__init__()
        if isinstance(net_arch, dict):
            pi_layers, vf_layers = list(net_arch.get("pi", [])), list(net_arch.get("vf", []))
        else:
            pi_layers = vf_layers = list(net_arch)
        if not 0 < actor_dim <= feature_dim:
            raise ValueError(f"actor_dim must be in [1, {feature_dim}]; got {actor_dim}")
        self.actor_dim = actor_dim
        self.policy_net = _mlp(actor_dim, pi_layers, activation_fn)
        self.value_net = _mlp(feature_dim, vf_layers, activation_fn)
        self.latent_dim_pi = pi_layers[-1] if pi_layers else actor_dim
        self.latent_dim_vf = vf_layers[-1] if vf_layers else feature_dim

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return self.policy_net(features[:, : self.actor_dim])

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.value_net(features)


class AsymmetricActorCriticPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` whose actor sees the first ``actor_dim`` observation entries only."""

    def __init__(self, *args, actor_dim: int, **kwargs):
        self.actor_dim = actor_dim
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = AsymmetricMlpExtractor(
            self.features_dim, self.actor_dim, self.net_arch, self.activation_fn
        )

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data["actor_dim"] = self.actor_dim
        return data
