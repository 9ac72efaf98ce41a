"""The paper's teachers as real processes for a local run: started if absent, stopped afterwards."""
from __future__ import annotations

import contextlib
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from teachers.paper import PAPER_TEACHERS, teacher_args
from teachers.pool import ZenohTeacherPool
from wire.processes import spawn_orch, stop_process
from wire.session import ZenohOptions

DISCOVERY_GRACE = 1.0


@dataclass
class StartedTeachers:
    """What a run waits for: the names it needs (or any one, for "live") and the processes it started."""

    pool: ZenohTeacherPool
    needed: list[str] | int
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)
    logs: dict[str, Path] = field(default_factory=dict)

    def ready(self, timeout: float) -> bool:
        """Wait for the needed teachers, failing fast if one we started dies (e.g. a bad option)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.pool.wait_for(self.needed, timeout=0.5):
                return True
            if any(process.poll() is not None for process in self.processes.values()):
                return False
        return False

    def describe(self) -> str:
        live = self.pool.live_teachers()
        dead = [name for name, process in self.processes.items() if process.poll() is not None]
        tails = "; ".join(f"{name} exited: {_tail(self.logs[name])}" for name in dead)
        return f"live: {live or 'none'}, needed: {self.needed}" + (f"; {tails}" if tails else "")


def _tail(path: Path) -> str:
    lines = path.read_text(errors="replace").strip().splitlines()
    return lines[-1] if lines else "no output"


@contextlib.contextmanager
def start_teachers(pool: ZenohTeacherPool, network: ZenohOptions, mode: str, env_name: str,
                   env_config: str | None) -> Iterator[StartedTeachers]:
    """For "paper", start whichever of teacher1/teacher2 is not already live on the network."""
    if mode == "live":
        yield StartedTeachers(pool, 1)
        return
    started = StartedTeachers(pool, sorted(PAPER_TEACHERS))
    pool.wait_for(started.needed, DISCOVERY_GRACE)
    live = set(pool.live_teachers())
    flags = [f"--connect={endpoint}" for endpoint in network.connect] + ["--experiment", network.experiment, "--env", env_name]
    if network.config_file:
        flags += ["--zenoh-config", network.config_file]
    if env_config:
        flags += ["--env-config", env_config]
    with tempfile.TemporaryDirectory(prefix="orch-teachers-") as log_dir:
        try:
            for name in PAPER_TEACHERS:
                if name not in live:
                    started.logs[name] = Path(log_dir) / f"{name}.log"
                    started.processes[name] = spawn_orch([*teacher_args(name), *flags], str(started.logs[name]))
            yield started
        finally:
            for process in started.processes.values():
                stop_process(process)
