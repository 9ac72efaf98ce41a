"""The learners (Random, SAGG-RIAC, SGIM-D, SGIM-IM): `run_learner(algorithm, seed, simulator, config)`."""
from workers.algorithms import UnknownAlgorithm, algorithm_names
from workers.config import ConfigError, LearnerConfig
from workers.run import MissingTeachers, RunOutput, run_learner
from workers.teaching import Demonstration, InProcessTeacherPool, TeacherPool

__all__ = [
    "ConfigError",
    "Demonstration",
    "InProcessTeacherPool",
    "LearnerConfig",
    "MissingTeachers",
    "RunOutput",
    "TeacherPool",
    "UnknownAlgorithm",
    "algorithm_names",
    "run_learner",
]
