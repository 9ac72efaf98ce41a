"""Decoding an action into the mallet's path: Gaussian distance weighting of key positions (paper eq. 1)."""

from __future__ import annotations

import numpy as np

from sim import libm
from sim.air_hockey_config import AirHockeyConfig


def decode_keys(actions: np.ndarray, config: AirHockeyConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Key x, key y (on the table) and key times, each (N, K).

    Time increments rather than absolute times keep t0 < t1 < ... without sorting, which would make
    the action-to-path map non-smooth.
    """
    k = config.key_positions
    key_x = actions[:, 0 : 2 * k : 2]
    key_y = (actions[:, 1 : 2 * k : 2] - 1.0) / 2.0
    increments = config.min_increment + config.increment_span * (actions[:, 2 * k :] + 1.0) / 2.0
    key_t = np.zeros((actions.shape[0], k))
    key_t[:, 1:] = np.cumsum(increments, axis=1)
    return key_x, key_y, key_t


def mallet_path(actions: np.ndarray, times: np.ndarray, config: AirHockeyConfig) -> tuple[np.ndarray, ...]:
    """Mallet x, y, vx, vy at each time, each (N, T), with analytic velocities.

    Each key is handled by elementwise operations only (no reductions over axes), so a row's result
    does not depend on how many other actions share the batch: batch and single calls agree bit for bit.
    The exponents are shifted by their maximum so that no weight underflows.
    """
    key_x, key_y, key_t = decode_keys(actions, config)
    t = times[None, :]
    offsets = [t - key_t[:, i : i + 1] for i in range(config.key_positions)]
    exponents = [-config.sigma * d * d for d in offsets]
    top = exponents[0]
    for e in exponents[1:]:
        top = np.maximum(top, e)
    weights = [libm.exp(e - top) for e in exponents]
    total = weights[0]
    for w in weights[1:]:
        total = total + w
    x = weights[0] * key_x[:, 0:1]
    y = weights[0] * key_y[:, 0:1]
    for i in range(1, config.key_positions):
        x = x + weights[i] * key_x[:, i : i + 1]
        y = y + weights[i] * key_y[:, i : i + 1]
    x = x / total
    y = y / total
    # du/dt = sum_i w_i g_i (u_i - u) / sum_j w_j, with g_i = dlog(w_i)/dt = -2 sigma (t - t_i).
    vx = np.zeros_like(x)
    vy = np.zeros_like(y)
    for i in range(config.key_positions):
        rate = weights[i] * (-2.0 * config.sigma) * offsets[i]
        vx = vx + rate * (key_x[:, i : i + 1] - x)
        vy = vy + rate * (key_y[:, i : i + 1] - y)
    return x, y, vx / total, vy / total
