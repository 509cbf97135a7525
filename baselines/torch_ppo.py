"""Small CleanRL-style PPO pieces for the baselines that SB3 cannot express (hybrid discrete + continuous
actions with masks, several policies in one network): MLPs, advantages along explicit chains, per-policy
advantage normalization and the clipped PPO loss.

Advantages are GAE(λ) along *chains*: step ``t`` continues at ``next_index[t]`` (a later step of the same
policy, or −1 where its chain ends), with ``next_value[t]`` the value of the state where that policy acts
next and ``terminal[t]`` zeroing it. A flat trajectory is the chain ``t → t + 1`` (ended at episode ends),
which gives exactly the usual GAE.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


def mlp(inputs: int, hidden: Sequence[int], outputs: int | None = None) -> nn.Sequential:
    """Tanh MLP (the 64-64 tanh of SB3's PPO by default); orthogonal init like SB3/CleanRL."""
    layers: list[nn.Module] = []
    width = inputs
    for h in hidden:
        layer = nn.Linear(width, h)
        nn.init.orthogonal_(layer.weight, np.sqrt(2))
        nn.init.zeros_(layer.bias)
        layers += [layer, nn.Tanh()]
        width = h
    if outputs is not None:
        layers.append(nn.Linear(width, outputs))
    return nn.Sequential(*layers)


def head(inputs: int, outputs: int, gain: float) -> nn.Linear:
    layer = nn.Linear(inputs, outputs)
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


def chain_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminals: np.ndarray,
    next_index: np.ndarray,
    gamma: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(advantages, returns) of GAE(λ) along chains (see the module docstring); every ``next_index[t]``
    must be −1 or greater than ``t``."""
    n = len(rewards)
    adv = np.zeros(n, dtype=np.float64)
    for t in range(n - 1, -1, -1):
        nonterminal = 0.0 if terminals[t] else 1.0
        delta = rewards[t] + gamma * nonterminal * next_values[t] - values[t]
        j = int(next_index[t])
        if j >= 0:
            if j <= t:
                raise ValueError(f"next_index[{t}] = {j} must point forward")
            adv[t] = delta + gamma * lam * nonterminal * adv[j]
        else:
            adv[t] = delta
    return adv, adv + np.asarray(values, dtype=np.float64)


def flat_next_index(dones: np.ndarray) -> np.ndarray:
    """The chain of a flat trajectory: ``t → t + 1`` unless step ``t`` ended an episode (or the rollout)."""
    n = len(dones)
    nxt = np.arange(1, n + 1, dtype=np.int64)
    nxt[np.asarray(dones, dtype=bool)] = -1
    nxt[-1] = -1
    return nxt


def normalize_per_group(adv: torch.Tensor, groups: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Advantages normalized to mean 0, std 1 separately within each group (policy index); a group with a
    single sample is only centred (so it becomes 0)."""
    out = adv.clone()
    for g in torch.unique(groups):
        sel = groups == g
        a = adv[sel]
        if a.numel() > 1:
            out[sel] = (a - a.mean()) / (a.std() + eps)
        else:
            out[sel] = a - a.mean()
    return out


def clipped_surrogate(new_logp: torch.Tensor, old_logp: torch.Tensor, adv: torch.Tensor, clip: float) -> torch.Tensor:
    """Per-sample PPO policy loss ``max(-A r, -A clip(r))``."""
    ratio = torch.exp(new_logp - old_logp)
    return torch.max(-adv * ratio, -adv * torch.clamp(ratio, 1.0 - clip, 1.0 + clip))


def minibatches(n: int, batch_size: int, generator: torch.Generator) -> list[torch.Tensor]:
    order = torch.randperm(n, generator=generator)
    return [order[i : i + batch_size] for i in range(0, n, batch_size)]
