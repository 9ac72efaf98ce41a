"""The `orch` entry point: one group, one subcommand per process kind."""
from __future__ import annotations

import click

from orchestrator.launch_cli import launch_command, status_command, worker_command
from orchestrator.run_cli import run_command
from orchestrator.sim_cli import sim_group
from orchestrator.teacher_cli import teacher_command
from results.cli import results_group


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="sgim-orch")
def main() -> None:
    """orch: run and extend Nguyen & Oudeyer (2012), SGIM-IM and its baselines, on zenoh.

    Every process (simulator, teacher, worker) is a zenoh session; by default everything stays on
    127.0.0.1. Results are Parquet files you can query with `orch results query` or any Parquet tool.
    """


main.add_command(launch_command)
main.add_command(run_command)
main.add_command(worker_command)
main.add_command(status_command)
main.add_command(sim_group)
main.add_command(teacher_command)
main.add_command(results_group)
