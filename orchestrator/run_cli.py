"""`orch run`: one learner, start to finish, against a local or remote simulator; the run lands in Parquet."""
from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from pathlib import Path

import click
import zenoh

import results
import sim
from orchestrator.local_teachers import start_teachers
from orchestrator.options import load_json_object, zenoh_options
from orchestrator.progress import run_progress
from orchestrator.sim_cli import build_env, env_options
from sim.client import RemoteSimulator
from teachers.exemplars import exemplar_table
from teachers.pool import ZenohTeacherPool
from wire.keys import Keys
from wire.lifecycle import setup_logging
from wire.rpc import PeerError
from wire.session import SessionError, ZenohOptions, free_tcp_endpoint, open_session
from workers.algorithms import UnknownAlgorithm, algorithm_names, get_algorithm
from workers.config import ConfigError, LearnerConfig
from workers.job import Job, JobResult, execute_job

log = logging.getLogger("orch.run")


def store(out: Path, result: JobResult, job: Job, overwrite: bool, keep_exemplars: bool) -> None:
    output = result.output
    if keep_exemplars:
        results.write_parquet_atomically(out / "exemplars" / f"algorithm={job.algorithm}" / f"{job.run_id}.parquet",
                                         exemplar_table(output.actions, output.effects))
    results.write_run(out, result.run_row, output.evaluations, output.episodes, overwrite=overwrite)


@contextlib.contextmanager
def connected(zenoh_flags: ZenohOptions, remote: bool, need_router: bool) -> Iterator[tuple[zenoh.Session | None, ZenohOptions]]:
    """A session on the user's network, or on a private loopback router when teachers must be started here."""
    if remote:
        with open_session(zenoh_flags) as session:
            yield session, zenoh_flags
    elif need_router:
        local = ZenohOptions(listen=(free_tcp_endpoint(),), experiment=zenoh_flags.experiment)
        with open_session(local) as session:
            yield session, ZenohOptions(connect=local.listen, experiment=zenoh_flags.experiment)
    else:
        yield None, zenoh_flags


@click.command("run")
@click.option("--algorithm", "-a", required=True, help=f"Learner to run: {', '.join(algorithm_names())}.")
@click.option("--seed", "-s", required=True, type=click.IntRange(min=0), help="Seed of every random stream of the run.")
@click.option("--actions", "-n", default=None, type=click.IntRange(min=1), help="Action budget [default: 10000, the paper's].")
@click.option("--out", "-o", "out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Results folder (created if missing); the run is added to it.")
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None,
              help="JSON object of learner config fields (see workers/config.py), e.g. {\"teacher_cost\": 100}.")
@click.option("--teachers", type=click.Choice(["paper", "live"]), default="paper", show_default=True,
              help="For sgim-*: paper starts (or reuses) teacher1 and teacher2; live uses the teachers already running.")
@click.option("--teacher-wait", default=1800.0, show_default=True, type=click.FloatRange(min=0),
              help="Seconds to wait for teachers (the first build of the paper's sets takes minutes; then it is cached).")
@click.option("--overwrite", is_flag=True, help="Replace this run if the folder already holds it.")
@click.option("--keep-exemplars", is_flag=True, help="Also store the run's (action, effect) exemplars, for `orch teacher --from`.")
@env_options
@click.option("--verbose", "-v", is_flag=True)
@zenoh_options
def run_command(algorithm: str, seed: int, actions: int | None, out: Path, config_file: str | None, teachers: str,
                teacher_wait: float, overwrite: bool, keep_exemplars: bool, env_name: str, env_config: str | None,
                verbose: bool, zenoh: ZenohOptions) -> None:
    """Run one learner and add the run to a Parquet results folder.

    Without --connect the simulator runs in this process. With --connect it is a running `orch sim`
    (or `orch launch`) on that zenoh network, and its environment is used. The SGIM learners need teachers: by default the
    paper's two are started as separate processes (and stopped afterwards), or reused if they
    are already live on the network.

    \b
    Examples:
      orch run -a sagg-riac -s 1 -o out/
      orch run -a sgim-im -s 1 -o out/
      orch run -a random -s 1 -o out/ --connect tcp/127.0.0.1:7447
    """
    setup_logging(verbose)
    try:
        chosen = get_algorithm(algorithm)
        config_values = load_json_object(config_file, "--config")
        if actions is not None:
            config_values["actions"] = actions
        learner_config = LearnerConfig.from_dict(config_values)
    except (UnknownAlgorithm, ConfigError) as exc:
        raise click.UsageError(str(exc)) from None
    remote = bool(zenoh.connect or zenoh.listen or zenoh.config_file)
    if chosen.needs_teachers and teachers == "live" and not remote:
        raise click.UsageError("--teachers live needs --connect to a network where teachers run")
    try:
        with connected(zenoh, remote, chosen.needs_teachers) as (session, network):
            keys = Keys(network.experiment)
            simulator = RemoteSimulator(session, keys) if remote else build_env(env_name, env_config)
            job = Job(algorithm, seed, simulator.env_id, simulator.config_dict(), learner_config, network.experiment)
            if not overwrite and job.run_id in results.completed_run_ids(out):
                raise click.ClickException(f"{out} already holds run {job.run_id}; pass --overwrite to replace it")
            with contextlib.ExitStack() as stack:
                pool = None
                if chosen.needs_teachers:
                    pool = stack.enter_context(contextlib.closing(
                        ZenohTeacherPool(session, keys, job.run_id, simulator, sim.env_digest(simulator))))
                    started = stack.enter_context(start_teachers(pool, network, teachers, env_name, env_config))
                    log.info("waiting for teachers %s (the first build of a set takes about a minute; it is cached after)",
                             started.needed)
                    if not started.ready(teacher_wait):
                        raise click.ClickException(f"teachers not live after {teacher_wait:g} s: {started.describe()}")
                with run_progress(f"{algorithm} seed {seed}", learner_config.actions) as progress:
                    result = execute_job(job, simulator, pool, progress)
                store(out, result, job, overwrite, keep_exemplars)
    except (SessionError, PeerError, results.ResultsError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"{job.run_id}: final mean benchmark error {result.output.final_error:.4f} -> {out}")
