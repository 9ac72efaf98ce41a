"""`orch sim`: serve an environment on zenoh, or benchmark it."""
from __future__ import annotations

import os
import socket
from collections.abc import Callable

import click

import sim
from orchestrator.options import load_json_object, zenoh_options
from sim.service import SimulatorService
from wire.keys import Keys, check_name
from wire.lifecycle import serve_until_stopped, setup_logging
from wire.session import SessionError, ZenohOptions


def build_env(env_name: str, env_config: str | None) -> sim.Simulator:
    """The environment of --env/--env-config, or a one-line error naming the bad name or field."""
    try:
        return sim.make(env_name, **load_json_object(env_config, "--env-config"))
    except sim.ConfigError as exc:
        raise click.UsageError(str(exc)) from None


def env_options(command: Callable) -> Callable:
    """--env and --env-config, shared by every command that builds an environment."""
    command = click.option("--env-config", type=click.Path(dir_okay=False), default=None,
                           help="JSON object of environment config overrides, e.g. {\"motor_noise\": 0.01}.")(command)
    return click.option("--env", "env_name", default="air-hockey-v1", show_default=True,
                        help=f"Registered environment name ({', '.join(sim.names())}).")(command)


@click.group("sim", invoke_without_command=True)
@env_options
@click.option("--instance", default=None, help="This simulator's name on the network. Default: sim-<host>-<pid>.")
@click.option("--verbose", "-v", is_flag=True, help="Log every refused request in detail.")
@zenoh_options
@click.pass_context
def sim_group(ctx: click.Context, env_name: str, env_config: str | None, instance: str | None, verbose: bool, zenoh: ZenohOptions) -> None:
    """Serve a simulator on zenoh until stopped (SIGTERM or Ctrl-C).

    Learners send it batches of actions and get back the effects. Start several for more
    throughput; a client switches to another live one if its simulator dies.

    \b
    Examples:
      orch sim --listen tcp/127.0.0.1:7447     # standalone: this process is the router
      orch sim --connect tcp/10.0.0.5:7447     # join a running `orch launch`
      orch sim bench                           # measure actions/s, in-process and over zenoh
    """
    if ctx.invoked_subcommand is not None:
        return
    setup_logging(verbose)
    env = build_env(env_name, env_config)
    name = instance or f"sim-{socket.gethostname()}-{os.getpid()}"
    try:
        keys = Keys(zenoh.experiment)
        check_name(name, "--instance")
        serve_until_stopped(zenoh, lambda session: SimulatorService(session, env, keys, name),
                            f"simulator {name} serving {env.env_id} under {keys.prefix}/sim/{name}")
    except (SessionError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None


@sim_group.command("bench")
@click.option("--actions", default=20_000, show_default=True, type=click.IntRange(min=1000), help="Random actions per measurement.")
@click.option("--repeats", default=5, show_default=True, type=click.IntRange(min=1), help="Repeats; medians are reported.")
def bench_command(actions: int, repeats: int) -> None:
    """Actions/s in-process and through a zenoh simulator in a separate process."""
    from sim.bench import run_benchmark

    run_benchmark(actions, repeats)
