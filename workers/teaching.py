"""What a learner needs from teachers, wherever they run: their names and one demonstration at a time."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Demonstration:
    """One exemplar (c, a, y) shown by a teacher."""

    teacher: str
    action: np.ndarray  # (A,)
    effect: np.ndarray  # (E,)
    context: np.ndarray


class TeacherPool(Protocol):
    """The teachers a run can ask; the zenoh-backed pool and the in-process one both fit."""

    def live_teachers(self) -> list[str]:
        """Names of the teachers alive now, sorted, so the order is deterministic."""
        ...

    def request_demo(self, name: str, request_number: int) -> Demonstration | None:
        """A demonstration, or None when the teacher timed out, replied badly or is gone."""
        ...


class InProcessTeacherPool:
    """Teachers that answer from in-memory demonstration sets, for tests and single-process runs.

    A teacher answers request k with a uniform draw from its set, from a Generator seeded with
    (teacher seed, k): the same requests get the same answers. Teachers can join and leave at any
    time, e.g. from a run's progress callback.
    """

    def __init__(self) -> None:
        self._teachers: dict[str, tuple[list[Demonstration], int]] = {}

    def join(self, name: str, demonstrations: list[Demonstration], seed: int = 0) -> None:
        if not demonstrations:
            raise ValueError(f"teacher {name!r} needs at least one demonstration")
        self._teachers[name] = (demonstrations, seed)

    def leave(self, name: str) -> None:
        self._teachers.pop(name, None)

    def live_teachers(self) -> list[str]:
        return sorted(self._teachers)

    def request_demo(self, name: str, request_number: int) -> Demonstration | None:
        if name not in self._teachers:
            return None
        demonstrations, seed = self._teachers[name]
        rng = np.random.default_rng([seed, request_number])
        return demonstrations[int(rng.integers(len(demonstrations)))]
