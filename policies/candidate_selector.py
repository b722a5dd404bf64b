"""The online candidate selector: one shared network scores each ranked candidate of ``-v3``.

``forceplan/BaxterForceSequence-v3`` offers, at every force, up to K ranked stable grasp
pairs with a feature row each (:data:`forceplan.envs.force_sequence.CANDIDATE_FEATURES`,
``LOOKAHEAD_FEATURES`` and ``HINDSIGHT_FEATURES``). :class:`CandidateScorer` (an SB3 features extractor) gives
every candidate one logit from the same small MLP over [its row, the episode context],
so the policy is the same function of a candidate wherever the ranking puts it:

    logit_k = MLP([candidates[k], k / (K - 1), context]),
    context = [force, progress, board, held]

(``k / (K - 1)`` is the candidate's place in the environment's ranking.)
The last layer starts at zero, so an untrained selector is uniform over the candidates
(no hand-set prior: what it learns beyond that comes from its training). Its features are
[logits (K), pooled context (hidden)]: :class:`CandidatePolicy` reads the first K as the
action logits and its value head reads all.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import Any

import torch as th
from gymnasium import spaces
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from forceplan.policies.proposer import _FirstColumns, _scale_inputs

#: The shipped selector: cloned from 400 expert episodes of ``-v3`` (``forceplan dataset
#: --env forceplan/BaxterForceSequence-v3 --episodes 400 --seed 0``), then 50,000 PPO
#: steps with ``configs/training_candidates.yaml`` (``selector_train_meta.json`` beside it).
SELECTOR_CHECKPOINT = Path(str(files("forceplan.policies"))) / "checkpoints" / "selector.zip"


class CandidateScorer(BaseFeaturesExtractor):
    """Scores each of the K candidates of a ``-v3`` observation with one shared MLP.

    Args:
        observation_space: The environment's Dict observation space (with ``candidates``
            of shape (K, C)).
        hidden: Width of the hidden layers.

    The features are [logits (K), pooled hidden (hidden)], ``features_dim = K + hidden``.
    """

    def __init__(self, observation_space: spaces.Dict, hidden: int = 64) -> None:
        K, C = observation_space["candidates"].shape
        super().__init__(observation_space, features_dim=K + hidden)
        self.n_candidates = int(K)
        ctx = 13 + 2 + 1  # scaled force and board, progress, "a grasp is held"
        self.body = nn.Sequential(
            nn.Linear(C + 1 + ctx, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh()
        )
        self.head = nn.Linear(hidden, 1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def hidden_rows(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        """The shared MLP's last hidden layer per candidate. Shape (B, K, hidden)."""
        cand = obs["candidates"]
        B, K, _ = cand.shape
        held = obs["grasps"][:, :1, 0]
        ctx = th.cat([_scale_inputs(obs["force"], obs["board"]), obs["progress"], held], dim=1)
        rank = th.linspace(0.0, 1.0, K, device=cand.device)[None, :, None].expand(B, K, 1)
        x = th.cat([cand, rank, ctx[:, None, :].expand(B, K, ctx.shape[1])], dim=2)
        return self.body(x)

    def logits(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        """One logit per candidate (before the mask). Shape (B, K)."""
        return self.head(self.hidden_rows(obs))[..., 0]

    def forward(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        h = self.hidden_rows(obs)
        valid = obs["candidates"][..., :1]
        pooled = (h * valid).sum(dim=1) / valid.sum(dim=1).clamp(min=1.0)
        return th.cat([self.head(h)[..., 0], pooled], dim=1)


class CandidatePolicy(MaskableActorCriticPolicy):
    """MaskablePPO policy whose action logits are :class:`CandidateScorer`'s logits.

    Defaults: the extractor is :class:`CandidateScorer`, no extra policy layers, a 64-64
    value MLP, no orthogonal re-initialisation (it would undo the zero start).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", CandidateScorer)
        kwargs.setdefault("net_arch", {"pi": [], "vf": [64, 64]})
        kwargs.setdefault("ortho_init", False)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = _FirstColumns(self.features_extractor.n_candidates)
        self.optimizer = self.optimizer_class(
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )


__all__ = ["SELECTOR_CHECKPOINT", "CandidatePolicy", "CandidateScorer"]
