"""`orch launch`, `orch worker` and `orch status`: the distributed comparison and the processes that join it."""
from __future__ import annotations

import dataclasses
import os
import signal
import socket
import threading
from pathlib import Path

import click

import results
from orchestrator.launch import PAPER_ALGORITHMS, LaunchPlan, Pools, default_workers, run_launch
from orchestrator.options import load_json_object, zenoh_options
from orchestrator.sim_cli import build_env, env_options
from results.cli import print_table
from results.summary import summary
from wire.keys import Keys, check_name
from wire.lifecycle import setup_logging, stop_on_signals
from wire.rpc import PeerError, request
from wire.session import SessionError, ZenohOptions, open_session
from workers.algorithms import UnknownAlgorithm, get_algorithm
from workers.config import ConfigError, LearnerConfig
from workers.messages import StatusReply
from workers.worker import Worker, WorkerSettings


def parse_seeds(text: str) -> tuple[int, ...]:
    """"10" means seeds 0..9; "3-5,8" lists them."""
    seeds: list[int] = []
    try:
        if text.isdigit():
            seeds = list(range(int(text)))
        else:
            for part in text.split(","):
                low, _, high = part.partition("-")
                seeds.extend(range(int(low), int(high or low) + 1))
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a count (10) or a list of seeds (0-4,7)", param_hint="--seeds") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise click.BadParameter(f"{text!r} must name at least one seed, all distinct and >= 0", param_hint="--seeds")
    return tuple(seeds)


def _interrupt(_signum: int, _frame: object) -> None:
    """SIGTERM takes Ctrl-C's path, so that the launch stops its children instead of orphaning them."""
    raise KeyboardInterrupt


@click.command("launch")
@click.option("--out", "-o", required=True, type=click.Path(file_okay=False, path_type=Path), help="Results folder; runs already complete there are skipped.")
@click.option("--seeds", default="10", show_default=True, help="How many seeds (10 = 0..9), or a list such as 0-4,7.")
@click.option("--algorithms", default=",".join(PAPER_ALGORITHMS), show_default=True, help="Comma-separated learners to compare.")
@click.option("--actions", "-n", default=None, type=click.IntRange(min=1), help="Actions per run [default: 10000, the paper's].")
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None, help="JSON object of learner config fields.")
@click.option("--workers", "-w", default=default_workers(), show_default=True, type=click.IntRange(min=0),
              help="Local worker processes (0: only workers that join from elsewhere).")
@click.option("--simulators", default=1, show_default=True, type=click.IntRange(min=0), help="Local `orch sim` processes.")
@click.option("--local-simulator", is_flag=True, help="Workers simulate in-process instead of querying `orch sim` (faster; same results).")
@click.option("--max-attempts", default=3, show_default=True, type=click.IntRange(min=1), help="Tries per job before it is recorded as failed.")
@env_options
@click.option("--verbose", "-v", is_flag=True)
@zenoh_options
def launch_command(out: Path, seeds: str, algorithms: str, actions: int | None, config_file: str | None, workers: int,
                   simulators: int, local_simulator: bool, max_attempts: int, env_name: str, env_config: str | None,
                   verbose: bool, zenoh: ZenohOptions) -> None:
    """Run the comparison: every (algorithm, seed) pair, on pools of separate processes.

    This process is the zenoh router (default tcp/127.0.0.1:7447; --listen tcp/0.0.0.0:7447 to take
    workers from other machines). It starts the simulators, the paper's teachers and the workers,
    shows progress, and prints the summary at the end. Stop it with Ctrl-C: stored runs are kept
    and the next launch into the same folder resumes.

    \b
    Examples:
      orch launch -o results/                                  # the paper's protocol, 10 seeds
      orch launch -o quick/ --seeds 2 --actions 2000
      orch launch -o results/ --listen tcp/0.0.0.0:7447        # then, elsewhere: orch worker --connect tcp/HOST:7447
    """
    setup_logging(verbose)
    try:
        names = tuple(name.strip() for name in algorithms.split(",") if name.strip())
        if not names:
            raise click.BadParameter("name at least one algorithm", param_hint="--algorithms")
        for name in names:
            get_algorithm(name)
            if names.count(name) > 1:
                raise click.BadParameter(f"{name!r} is listed twice", param_hint="--algorithms")
        values = load_json_object(config_file, "--config") | ({"actions": actions} if actions else {})
        learner_config = LearnerConfig.from_dict(values)
    except (UnknownAlgorithm, ConfigError) as exc:
        raise click.UsageError(str(exc)) from None
    env = build_env(env_name, env_config)
    env_args = ("--env", env_name) + (("--env-config", str(Path(env_config).resolve())) if env_config else ())
    plan = LaunchPlan(names, parse_seeds(seeds), env.env_id, env.config_dict(), learner_config, zenoh.experiment)
    previous_sigterm = signal.signal(signal.SIGTERM, _interrupt)
    try:
        queue = run_launch(plan, out, zenoh, Pools(workers, simulators, local_simulator, env_args), max_attempts)
    except KeyboardInterrupt:
        raise click.ClickException(f"interrupted; the runs stored in {out} are kept, and the same command resumes") from None
    except (SessionError, results.ResultsError) as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
    counts = queue.counts()
    skipped = len(plan.jobs()) - len(queue.jobs)
    click.echo(f"{counts['done']} runs stored, {counts['failed']} failed, {skipped} already complete -> {out}")
    print_table(summary(out))


@click.command("worker")
@click.option("--id", "worker_id", default=None, help="Worker name, unique in the experiment. Default: <host>-<pid>.")
@click.option("--local-simulator", is_flag=True, help="Simulate in-process instead of querying a live `orch sim`.")
@click.option("--teacher-wait", default=1800.0, show_default=True, type=click.FloatRange(min=0), help="Seconds to wait for a job's teachers.")
@click.option("--verbose", "-v", is_flag=True)
@zenoh_options
def worker_command(worker_id: str | None, local_simulator: bool, teacher_wait: float, verbose: bool, zenoh: ZenohOptions) -> None:
    """Join a running launch and take jobs until it has none left.

    \b
    Example, on a second machine:
      orch worker --connect tcp/10.0.0.5:7447
    """
    setup_logging(verbose)
    host = socket.gethostname()
    name = worker_id or f"{host}-{os.getpid()}"
    try:
        check_name(name, "--id")
        stop = threading.Event()
        with stop_on_signals(stop), open_session(zenoh) as session:
            done = Worker(session, Keys(zenoh.experiment), WorkerSettings(name, host, local_simulator, teacher_wait), stop).run()
    except (SessionError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"worker {name}: {done} runs completed")


@click.command("status")
@click.option("--timeout", default=5.0, show_default=True, type=click.FloatRange(min=0.1))
@zenoh_options
def status_command(timeout: float, zenoh: ZenohOptions) -> None:
    """What a running launch is doing: runs done, running and queued; workers, teachers and simulators."""
    try:
        with open_session(dataclasses.replace(zenoh, connect_timeout_ms=int(timeout * 1000))) as session:
            status = request(session, Keys(zenoh.experiment).status(), None, StatusReply, timeout)
    except (SessionError, PeerError) as exc:
        raise click.ClickException(f"no launch answered for experiment {zenoh.experiment!r}: {exc}") from None
    click.echo(f"experiment {status.experiment}: {status.done} done, {len(status.running)} running, "
               f"{status.queued} queued, {status.failed} failed")
    for run_id, worker in sorted(status.running.items()):
        click.echo(f"  running {run_id} on {worker}")
    click.echo(f"workers: {', '.join(status.workers) or 'none'}")
    click.echo(f"teachers: {', '.join(status.teachers) or 'none'}")
    click.echo(f"simulators: {', '.join(status.simulators) or 'none'}")
