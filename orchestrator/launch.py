"""`orch launch`: the paper's protocol, one job per (algorithm, seed), on pools of separate processes.

The orchestrator is the zenoh router. It starts a simulator, the teachers the SGIM learners need
and one worker per core; more of each can join from other processes or machines at any time.
Runs already complete in the output folder are skipped, so a launch can be resumed.
"""
from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import results
from orchestrator.coordinator import Coordinator
from orchestrator.launch_view import LaunchView
from orchestrator.queue import JobQueue
from orchestrator.supervisor import Supervisor
from teachers.paper import PAPER_TEACHERS, teacher_args
from wire.keys import Keys
from wire.session import DEFAULT_ENDPOINT, ZenohOptions, open_session
from workers.algorithms import get_algorithm
from workers.config import LearnerConfig
from workers.job import Job, package_versions

log = logging.getLogger("orch.launch")
PAPER_ALGORITHMS = ("random", "sagg-riac", "sgim-d", "sgim-im")


@dataclass(frozen=True)
class LaunchPlan:
    algorithms: tuple[str, ...]
    seeds: tuple[int, ...]
    env_name: str
    env_config: dict
    learner_config: LearnerConfig
    experiment: str

    def jobs(self) -> list[Job]:
        """Seed by seed, so that a launch stopped early has balanced results for every algorithm."""
        return [Job(algorithm, seed, self.env_name, self.env_config, self.learner_config, self.experiment)
                for seed in self.seeds for algorithm in self.algorithms]

    @property
    def teachers(self) -> list[str]:
        social = any(get_algorithm(algorithm).needs_teachers for algorithm in self.algorithms)
        return sorted(PAPER_TEACHERS) if social else []


@dataclass(frozen=True)
class Pools:
    workers: int
    simulators: int
    local_simulator: bool
    env_args: tuple[str, ...] = ()


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def local_endpoint(listen: tuple[str, ...]) -> str:
    """Where local children connect: the first listen endpoint, with a wildcard host made loopback."""
    endpoint = listen[0] if listen else DEFAULT_ENDPOINT
    return endpoint.replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]")


def run_launch(plan: LaunchPlan, out: Path, network: ZenohOptions, pools: Pools, max_attempts: int = 3) -> JobQueue:
    """Run every job not yet complete in `out`; return the queue, which says what was done and failed."""
    complete = results.completed_run_ids(out)
    todo = [job for job in plan.jobs() if job.run_id not in complete]
    log.info("%d of %d runs to do (%d already complete in %s)", len(todo), len(plan.jobs()), len(plan.jobs()) - len(todo), out)
    queue = JobQueue(todo, max_attempts)
    if not todo:
        return queue
    router = ZenohOptions(connect=network.connect, listen=network.listen or (DEFAULT_ENDPOINT,),
                          config_file=network.config_file, mode="router", experiment=plan.experiment)
    keys = Keys(plan.experiment)
    view = LaunchView(len(todo), plan.learner_config.actions)
    with open_session(router) as session:
        coordinator = Coordinator(session, keys, queue, out, plan.teachers, on_progress=view.update)
        supervisor = Supervisor(out / "logs" / plan.experiment)
        try:
            _start_children(supervisor, plan, pools, local_endpoint(router.listen), coordinator)
            with view:
                while not queue.finished:
                    supervisor.restart_dead()
                    view.refresh(queue.counts(), queue.running(), coordinator.alive("workers"))
                    time.sleep(0.25)
                view.refresh(queue.counts(), queue.running(), coordinator.alive("workers"))
            _let_workers_hear_done(coordinator)
        finally:
            supervisor.stop_all()
            coordinator.close()
    _record_failures(out, queue)
    return queue


def _let_workers_hear_done(coordinator: Coordinator, grace: float = 3.0) -> None:
    """An idle worker learns that no work is left only from its next claim (every 0.5 s): keep answering
    "done" until every worker token is gone, or for `grace` seconds, so that external workers exit at once
    instead of waiting out their patience for a router that closed under them."""
    deadline = time.monotonic() + grace
    while coordinator.alive("workers") and time.monotonic() < deadline:
        time.sleep(0.05)


def _start_children(supervisor: Supervisor, plan: LaunchPlan, pools: Pools, endpoint: str, coordinator: Coordinator) -> None:
    flags = ["--connect", endpoint, "--experiment", plan.experiment]
    env = list(pools.env_args)
    if not pools.local_simulator:
        for index in range(pools.simulators):
            supervisor.start(f"sim-{index}", ["sim", *flags, *env, "--instance", f"{plan.experiment}-sim-{index}"])
    time.sleep(0.5)  # let teachers already on the network show their tokens before deciding to start ours
    for name in plan.teachers:
        if name not in coordinator.alive("teachers"):
            supervisor.start(name, [*teacher_args(name), *flags, *env])
    for index in range(pools.workers):
        worker = ["worker", *flags, "--id", f"{plan.experiment}-w{index}"] + (["--local-simulator"] if pools.local_simulator else [])
        supervisor.start(f"worker-{index}", worker)


def _record_failures(out: Path, queue: JobQueue) -> None:
    """A job out of attempts still gets a runs row, with status failed, so the gap is visible in the results."""
    now = datetime.now(timezone.utc)
    for failure in queue.failures():
        job = failure.job
        row = {"run_id": job.run_id, "experiment": job.experiment, "algorithm": job.algorithm, "seed": job.seed,
               "env_name": job.env_name, "env_config": job.env_config, "learner_config": job.learner_config.to_dict(),
               "status": "failed", "attempts": failure.attempts, "worker": "", "host": "", "started_at": now,
               "finished_at": now, "wall_seconds": 0.0, "final_error": None, "package_versions": package_versions(),
               "git_revision": None}
        log.error("%s failed after %d attempts: %s", job.run_id, failure.attempts, failure.reason)
        results.write_run(out, row, [], [])
