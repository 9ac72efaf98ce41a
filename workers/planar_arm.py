"""A smooth toy Simulator, a planar arm, for checking learners where air hockey is too slow or too hard.

The effect is where the hand ends up (its x, or its (x, y)); a hand below the table line y < 0
is a miss, so learners meet misses as they do in air hockey, but far more hits.
"""
from __future__ import annotations

import numpy as np

from sim.spaces import Box


class PlanarArm:
    """Joint angles a_k·π, links of decreasing length summing to 1, so the hand stays in the unit disc."""

    env_id = "planar-arm"

    def __init__(self, joints: int = 3, effect_dim: int = 1) -> None:
        if effect_dim not in (1, 2):
            raise ValueError(f"effect_dim must be 1 or 2, got {effect_dim}")
        lengths = 0.5 ** np.arange(joints)
        self._lengths = lengths / lengths.sum()
        self.action_space = Box.uniform(joints, -1.0, 1.0)
        self.effect_space = Box.uniform(effect_dim, -1.0, 1.0)
        self.context = np.zeros(1)
        self.calls = 0

    def config_dict(self) -> dict:
        return {"joints": self.action_space.dim, "effect_dim": self.effect_space.dim}

    def execute(self, actions: np.ndarray) -> np.ndarray:
        actions = self.action_space.check_batch(actions, "actions")
        self.calls += 1
        angles = np.cumsum(actions * np.pi, axis=1)
        hand = np.stack([np.cos(angles) @ self._lengths, np.sin(angles) @ self._lengths], axis=1)
        effects = hand[:, : self.effect_space.dim].copy()
        effects[hand[:, 1] < 0] = np.nan
        return effects
