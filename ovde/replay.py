"""A ring replay buffer in preallocated tensors, sampled by index with an explicit generator."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor


@dataclass
class Batch:
    """A minibatch of transitions; ``terminated`` masks bootstrapping, truncation does not."""

    obs: Tensor
    """[B, O]"""
    action: Tensor
    """[B, A], in the policy's [-1, 1] space"""
    reward: Tensor
    """[B]"""
    next_obs: Tensor
    """[B, O]"""
    terminated: Tensor
    """[B], 1.0 where the episode ended in a terminal state"""


class ReplayBuffer:
    """Fixed-capacity FIFO of (s, a, r, s', terminated), float32, on one device.

    Memory is the raw transition bytes: (2 O + A + 2) * 4 bytes per slot, nothing else.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int,
                 device: torch.device | str = "cpu") -> None:
        if capacity < 1:
            raise ValueError(f"buffer_size={capacity}: must be >= 1")
        self.capacity, self.obs_dim, self.act_dim = capacity, obs_dim, act_dim
        self.device = torch.device(device)
        kw: dict[str, Any] = {"dtype": torch.float32, "device": self.device}
        self.obs = torch.zeros(capacity, obs_dim, **kw)
        self.action = torch.zeros(capacity, act_dim, **kw)
        self.reward = torch.zeros(capacity, **kw)
        self.next_obs = torch.zeros(capacity, obs_dim, **kw)
        self.terminated = torch.zeros(capacity, **kw)
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    @property
    def nbytes(self) -> int:
        return sum(t.element_size() * t.nelement() for t in self._tensors().values())

    def _tensors(self) -> dict[str, Tensor]:
        return {"obs": self.obs, "action": self.action, "reward": self.reward,
                "next_obs": self.next_obs, "terminated": self.terminated}

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray,
            terminated: bool) -> None:
        """Store one transition, overwriting the oldest when full."""
        i = self.pos
        self.obs[i] = torch.as_tensor(obs, dtype=torch.float32)
        self.action[i] = torch.as_tensor(action, dtype=torch.float32)
        self.reward[i] = float(reward)
        self.next_obs[i] = torch.as_tensor(next_obs, dtype=torch.float32)
        self.terminated[i] = float(terminated)
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator) -> Batch:
        """Uniform sample with replacement of ``batch_size`` stored transitions."""
        if self.size == 0:
            raise RuntimeError("cannot sample from an empty replay buffer")
        idx = torch.randint(0, self.size, (batch_size,), generator=generator,
                            device=generator.device)
        if idx.device != self.device:
            idx = idx.to(self.device)
        return Batch(self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx],
                     self.terminated[idx])

    def state_dict(self) -> dict[str, Any]:
        """Only the filled part, so a checkpoint of a young run stays small."""
        n = self.size
        out: dict[str, Any] = {k: v[:n].clone() for k, v in self._tensors().items()}
        out["pos"] = torch.tensor(self.pos)
        out["size"] = torch.tensor(n)
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        n = int(state["size"])
        if n > self.capacity:
            raise ValueError(f"replay state holds {n} transitions; capacity is {self.capacity}")
        for k, v in self._tensors().items():
            if tuple(state[k].shape[1:]) != tuple(v.shape[1:]):
                raise ValueError(f"replay state {k} has shape {tuple(state[k].shape)}; expected "
                                 f"[*, {', '.join(map(str, v.shape[1:]))}]")
            v[:n] = state[k].to(v.device)
        self.size = n
        self.pos = int(state["pos"])
