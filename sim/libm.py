"""Elementwise exp, cos and sin from the C library, rounded alike on every CPU.

Where the CPU has AVX-512, numpy takes these with vectorised code of its own, which rounds differently
from libm in the last bit: the same action then gave a different effect, hence a different run, on
another machine. These apply Python's math functions (libm's) element by element, as the compiled
air-hockey kernel does.
"""

from __future__ import annotations

import math

import numpy as np

_EXP = np.frompyfunc(math.exp, 1, 1)
_COS = np.frompyfunc(math.cos, 1, 1)
_SIN = np.frompyfunc(math.sin, 1, 1)


def exp(values: np.ndarray) -> np.ndarray:
    return np.asarray(_EXP(values), dtype=np.float64)


def cos(values: np.ndarray) -> np.ndarray:
    return np.asarray(_COS(values), dtype=np.float64)


def sin(values: np.ndarray) -> np.ndarray:
    return np.asarray(_SIN(values), dtype=np.float64)
