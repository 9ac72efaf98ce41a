"""The air-hockey physics of `sim.air_hockey` compiled with numba, equal to it bit for bit.

The plain implementation (sim/air_hockey.py, sim/mallet.py, sim/puck_flight.py) stays the reference;
this is the same arithmetic, operation for operation, without numpy's per-call cost on small batches.
Both take the mallet weights' exponentials with libm's exp (math.exp here, sim.libm there: numpy's own
vectorised exp rounds differently on some CPUs), and the strike and corner normals use `py_hypot`,
CPython's math.hypot algorithm, instead of libm's hypot, which rounds differently.
tests/sim/test_kernel.py checks the equality on random actions, strikes and other configs.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# Kinds of flight event, in the order the reference's _next_event tests them.
_NONE, _X_MAX, _X_MIN, _TOP, _Y_MIN, _BOX_BOTTOM, _BOX_TOP, _BOX_LEFT, _BOX_RIGHT, _CORNER = range(10)
_SPLITTER = 134217729.0  # 2**27 + 1: Veltkamp's split of a double into two halves of 26 bits


@numba.njit(cache=True)
def _exact_product(x: float, y: float) -> tuple[float, float]:
    """x*y and its rounding error, exactly (Dekker), as CPython's hypot takes squares."""
    z = x * y
    tx = _SPLITTER * x
    xh = tx - (tx - x)
    xl = x - xh
    ty = _SPLITTER * y
    yh = ty - (ty - y)
    yl = y - yh
    return z, (((xh * yh - z) + xh * yl) + xl * yh) + xl * yl


@numba.njit(cache=True)
def py_hypot(x: float, y: float) -> float:
    """math.hypot(x, y) for finite x and y not both subnormal, rounded as CPython rounds it.

    CPython scales by a power of two, sums the exact squares with their errors carried apart, takes
    the root, and corrects it once by Newton's step; libm's hypot rounds differently in ~0.5 % of cases.
    """
    ax, ay = abs(x), abs(y)
    biggest = ax if ax > ay else ay
    if biggest == 0.0:
        return biggest
    _, exponent = math.frexp(biggest)
    scale = math.ldexp(1.0, -exponent)
    total, frac1, frac2 = 1.0, 0.0, 0.0
    for value in (ax * scale, ay * scale):
        high, low = _exact_product(value, value)
        summed = total + high
        frac2 += (total - summed) + high
        frac1 += low
        total = summed
    h = math.sqrt(total - 1.0 + (frac1 + frac2))
    high, low = _exact_product(-h, h)
    summed = total + high
    frac2 += (total - summed) + high
    frac1 += low
    total = summed
    h += (total - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


@numba.njit(cache=True)
def _may_touch(actions: np.ndarray, row: int, keys: int, puck_box: np.ndarray, reach: float) -> bool:
    """False only if the mallet cannot come within reach of the unstruck puck.

    The mallet is a weighted mean of its keys, so it stays in their bounding box (to a few ulps: the
    margin covers them); `puck_box` bounds the unstruck puck while it can be struck.
    """
    low_x, high_x, low_y, high_y = math.inf, -math.inf, math.inf, -math.inf
    for i in range(keys):
        x = actions[row, 2 * i]
        y = (actions[row, 2 * i + 1] - 1.0) / 2.0
        low_x, high_x = min(low_x, x), max(high_x, x)
        low_y, high_y = min(low_y, y), max(high_y, y)
    gap = reach + 1e-9
    return not (
        low_x - puck_box[1] > gap
        or puck_box[0] - high_x > gap
        or low_y - puck_box[3] > gap
        or puck_box[2] - high_y > gap
    )


@numba.njit(cache=True)
def mallet_weights(
    actions: np.ndarray,
    times: np.ndarray,
    keys: int,
    sigma: float,
    min_increment: float,
    span: float,
    puck_box: np.ndarray,
    reach: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For the actions that may touch the puck: their rows, key x, y, times (M, K), and the mallet weights
    exp(−σ(t − t_i)² less its maximum over keys) (M, K, T). `simulate` does the rest.
    """
    n, steps = actions.shape[0], times.shape[0]
    rows = np.empty(n, dtype=np.int64)
    m = 0
    for row in range(n):
        if _may_touch(actions, row, keys, puck_box, reach):
            rows[m] = row
            m += 1
    rows = rows[:m]
    key_x = np.empty((m, keys))
    key_y = np.empty((m, keys))
    key_t = np.empty((m, keys))
    weights = np.empty((m, keys, steps))
    for c in range(m):
        row = rows[c]
        elapsed = 0.0
        for i in range(keys):
            key_x[c, i] = actions[row, 2 * i]
            key_y[c, i] = (actions[row, 2 * i + 1] - 1.0) / 2.0
            if i > 0:
                elapsed = elapsed + (min_increment + span * (actions[row, 2 * keys + i - 1] + 1.0) / 2.0)
            key_t[c, i] = elapsed
        for j in range(steps):
            top = -math.inf
            for i in range(keys):
                offset = times[j] - key_t[c, i]
                exponent = -sigma * offset * offset
                weights[c, i, j] = exponent
                if i == 0 or exponent > top:
                    top = exponent
            for i in range(keys):
                weights[c, i, j] = math.exp(weights[c, i, j] - top)
    return rows, key_x, key_y, key_t, weights


@numba.njit(cache=True)
def _mallet_position(
    weights: np.ndarray, key_x: np.ndarray, key_y: np.ndarray, row: int, j: int
) -> tuple[float, float, float]:
    keys = key_x.shape[1]
    total = weights[row, 0, j]
    for i in range(1, keys):
        total = total + weights[row, i, j]
    x = weights[row, 0, j] * key_x[row, 0]
    y = weights[row, 0, j] * key_y[row, 0]
    for i in range(1, keys):
        x = x + weights[row, i, j] * key_x[row, i]
        y = y + weights[row, i, j] * key_y[row, i]
    return x / total, y / total, total


@numba.njit(cache=True)
def _mallet_velocity(
    weights: np.ndarray,
    key_x: np.ndarray,
    key_y: np.ndarray,
    key_t: np.ndarray,
    row: int,
    j: int,
    t: float,
    sigma: float,
    x: float,
    y: float,
    total: float,
) -> tuple[float, float]:
    vx, vy = 0.0, 0.0
    for i in range(key_x.shape[1]):
        rate = weights[row, i, j] * (-2.0 * sigma) * (t - key_t[row, i])
        vx = vx + rate * (key_x[row, i] - x)
        vy = vy + rate * (key_y[row, i] - y)
    return vx / total, vy / total


@numba.njit(cache=True)
def _next_event(x: float, y: float, vx: float, vy: float, table: np.ndarray) -> tuple[float, int, float, float]:
    """Time to the first wall, face, corner or top contact: the reference's _next_event, test for test."""
    x_min, x_max, y_min, y_top = table[0], table[1], table[2], table[3]
    x0, x1, y0, y1, r = table[4], table[5], table[6], table[7], table[8]
    best, kind, cx, cy = math.inf, _NONE, 0.0, 0.0
    if vx > 0:
        dt = (x_max - x) / vx
        best, kind = (dt if dt > 0.0 else 0.0), _X_MAX
    elif vx < 0:
        dt = (x_min - x) / vx
        best, kind = (dt if dt > 0.0 else 0.0), _X_MIN
    if vy > 0:
        dt = (y_top - y) / vy
        dt = dt if dt > 0.0 else 0.0
        if dt < best:
            best, kind = dt, _TOP
    elif vy < 0:
        dt = (y_min - y) / vy
        dt = dt if dt > 0.0 else 0.0
        if dt < best:
            best, kind = dt, _Y_MIN
    if vy > 0 and y <= y0 - r:
        dt = (y0 - r - y) / vy
        if dt < best and x0 <= x + vx * dt <= x1:
            best, kind = dt, _BOX_BOTTOM
    elif vy < 0 and y >= y1 + r:
        dt = (y1 + r - y) / vy
        if dt < best and x0 <= x + vx * dt <= x1:
            best, kind = dt, _BOX_TOP
    if vx > 0 and x <= x0 - r:
        dt = (x0 - r - x) / vx
        if dt < best and y0 <= y + vy * dt <= y1:
            best, kind = dt, _BOX_LEFT
    elif vx < 0 and x >= x1 + r:
        dt = (x1 + r - x) / vx
        if dt < best and y0 <= y + vy * dt <= y1:
            best, kind = dt, _BOX_RIGHT
    speed2 = vx * vx + vy * vy
    for corner in range(4):
        px = x0 if corner < 2 else x1
        py = y0 if corner % 2 == 0 else y1
        dx, dy = x - px, y - py
        approach = dx * vx + dy * vy
        if approach >= 0:
            continue
        disc = approach * approach - speed2 * (dx * dx + dy * dy - r * r)
        if disc < 0:
            continue
        dt = (-approach - math.sqrt(disc)) / speed2
        dt = dt if dt > 0.0 else 0.0
        if dt < best:
            best, kind, cx, cy = dt, _CORNER, px, py
    return best, kind, cx, cy


@numba.njit(cache=True)
def _bounce(
    kind: int, cx: float, cy: float, x: float, y: float, vx: float, vy: float, table: np.ndarray
) -> tuple[float, float, float, float]:
    x_min, x_max, y_min, x0, x1, y0, y1, r = (
        table[0],
        table[1],
        table[2],
        table[4],
        table[5],
        table[6],
        table[7],
        table[8],
    )
    if kind == _X_MAX:
        return x_max, y, -vx, vy
    if kind == _X_MIN:
        return x_min, y, -vx, vy
    if kind == _Y_MIN:
        return x, y_min, vx, -vy
    if kind == _BOX_BOTTOM:
        return x, y0 - r, vx, -vy
    if kind == _BOX_TOP:
        return x, y1 + r, vx, -vy
    if kind == _BOX_LEFT:
        return x0 - r, y, -vx, vy
    if kind == _BOX_RIGHT:
        return x1 + r, y, -vx, vy
    nx, ny = x - cx, y - cy
    norm = py_hypot(nx, ny)
    nx, ny = nx / norm, ny / norm
    dot = vx * nx + vy * ny
    return cx + nx * r, cy + ny * r, vx - 2 * dot * nx, vy - 2 * dot * ny


@numba.njit(cache=True)
def _fly(
    t: float,
    x: float,
    y: float,
    vx: float,
    vy: float,
    until: float,
    table: np.ndarray,
    max_bounces: int,
    segments: np.ndarray,
) -> tuple[np.ndarray, int, bool, float, float, bool]:
    """TableGeometry.fly into `segments` (grown when full): (segments, count, reached top, its t, its x, complete)."""
    segments[0, 0], segments[0, 1], segments[0, 2], segments[0, 3], segments[0, 4] = t, x, y, vx, vy
    count = 1
    for _ in range(max_bounces):
        dt, kind, cx, cy = _next_event(x, y, vx, vy, table)
        if t + dt > until:
            return segments, count, False, 0.0, 0.0, True
        t += dt
        x += vx * dt
        y += vy * dt
        if kind == _TOP:
            return segments, count, True, t, x, True
        x, y, vx, vy = _bounce(kind, cx, cy, x, y, vx, vy, table)
        if count == segments.shape[0]:
            grown = np.empty((2 * count, 5))
            grown[:count] = segments
            segments = grown
        segments[count, 0], segments[count, 1], segments[count, 2] = t, x, y
        segments[count, 3], segments[count, 4] = vx, vy
        count += 1
    return segments, count, False, 0.0, 0.0, False


@numba.njit(cache=True)
def _state_at(segments: np.ndarray, count: int, t: float) -> tuple[float, float, float, float]:
    """The puck at time t from the last segment starting at or before t."""
    k = 0
    while k + 1 < count and segments[k + 1, 0] <= t:
        k += 1
    elapsed = t - segments[k, 0]
    return (
        segments[k, 1] + segments[k, 3] * elapsed,
        segments[k, 2] + segments[k, 4] * elapsed,
        segments[k, 3],
        segments[k, 4],
    )


@numba.njit(cache=True)
def simulate(
    n: int,
    rows: np.ndarray,
    key_x: np.ndarray,
    key_y: np.ndarray,
    key_t: np.ndarray,
    weights: np.ndarray,
    times: np.ndarray,
    free: np.ndarray,
    strikable: np.ndarray,
    sigma: float,
    reach: float,
    table: np.ndarray,
    max_bounces: int,
    horizon: float,
) -> np.ndarray:
    """Effects (n,) from the keys and weights of `rows` (the others miss): AirHockeyEnv._simulate and
    _follow, compiled. `free` (4, T) is the unstruck puck on the grid; `table` holds x_min, x_max, y_min, y_top, the
    obstacle box x0, x1, y0, y1 and the puck radius.
    """
    steps = times.shape[0]
    effects = np.full(n, np.nan)
    reach2 = reach * reach
    segments = np.empty((64, 5))
    for row in range(key_x.shape[0]):
        k = -1
        for j in range(steps):
            if not strikable[j]:
                continue
            mx, my, total = _mallet_position(weights, key_x, key_y, row, j)
            dx, dy = free[0, j] - mx, free[1, j] - my
            if dx * dx + dy * dy <= reach2:
                mvx, mvy = _mallet_velocity(weights, key_x, key_y, key_t, row, j, times[j], sigma, mx, my, total)
                if dx * (free[2, j] - mvx) + dy * (free[3, j] - mvy) < 0:
                    k = j
                    break
        if k < 0:
            continue
        px, py, pvx, pvy = free[0, k], free[1, k], free[2, k], free[3, k]
        while True:
            t = times[k]
            mx, my, total = _mallet_position(weights, key_x, key_y, row, k)
            mvx, mvy = _mallet_velocity(weights, key_x, key_y, key_t, row, k, t, sigma, mx, my, total)
            dx, dy = px - mx, py - my
            norm = py_hypot(dx, dy)
            if norm != 0.0:
                nx, ny = dx / norm, dy / norm
                rx, ry = pvx - mvx, pvy - mvy
                dot = rx * nx + ry * ny
                pvx, pvy = mvx + rx - 2 * dot * nx, mvy + ry - 2 * dot * ny
            segments, count, top, top_t, top_x, complete = _fly(t, px, py, pvx, pvy, 1.0, table, max_bounces, segments)
            stop = steps
            if top:
                stop = np.searchsorted(times, top_t, side="left")
            again, seg = -1, 0
            for j in range(k + 1, stop):
                tau = times[j]
                while seg + 1 < count and segments[seg + 1, 0] <= tau:
                    seg += 1
                elapsed = tau - segments[seg, 0]
                qx = segments[seg, 1] + segments[seg, 3] * elapsed
                qy = segments[seg, 2] + segments[seg, 4] * elapsed
                mx, my, total = _mallet_position(weights, key_x, key_y, row, j)
                dx, dy = qx - mx, qy - my
                if dx * dx + dy * dy <= reach2:
                    mvx, mvy = _mallet_velocity(weights, key_x, key_y, key_t, row, j, tau, sigma, mx, my, total)
                    if dx * (segments[seg, 3] - mvx) + dy * (segments[seg, 4] - mvy) < 0:
                        again = j
                        px, py, pvx, pvy = qx, qy, segments[seg, 3], segments[seg, 4]
                        break
            if again >= 0:
                k = again
                continue
            if not top:
                x, y, vx, vy = _state_at(segments, count, 1.0)
                segments, count, top, top_t, top_x, complete = _fly(
                    1.0, x, y, vx, vy, horizon, table, max_bounces, segments
                )
            if top and complete:
                value = top_x / table[1]
                value = value if value > -1.0 else -1.0
                effects[rows[row]] = value if value < 1.0 else 1.0
            break
    return effects
