"""Entry point of the ``jumplab`` command.

Commands are registered by name in ``COMMANDS`` and imported only when used (or when
``--help`` lists them), so start-up stays fast: command modules import click at module level
and everything heavy (numpy, numba, matplotlib) inside the command function.

Every :class:`~pipeline.errors.JumplabError` becomes one sentence on stderr and exit status 2.
The global options (:data:`GLOBAL_FLAGS`) may stand before or after the subcommand.
"""

from __future__ import annotations

import importlib
import logging
import sys

import click

from pipeline import __version__

# name -> "module:attribute" of a click command
COMMANDS: dict[str, str] = {
    "domain": "cli.domain:domain",
    "simulate": "cli.simulate:simulate",
    "events": "cli.events:events",
    "export-c3d": "cli.export_c3d:export_c3d",
    "export-mcap": "cli.export_mcap:export_mcap",
    "export-opensim": "cli.export_opensim:export_opensim",
    "inspect": "cli.inspect:inspect_command",
    "run": "cli.run:run",
    "study": "cli.run:study",
    "torque2d": "cli.torque2d:torque2d",
    "validate": "cli.validate:validate_command",
}
GLOBAL_FLAGS = ("-q", "--quiet", "-v", "--verbose")
"""Flags of the ``jumplab`` group that are also accepted after the subcommand."""


class LazyGroup(click.Group):
    """A click group whose subcommands live in ``COMMANDS`` and are imported on demand."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        """Move the global flags found after the subcommand (up to a ``--``) to the front."""
        end = args.index("--") if "--" in args else len(args)
        flags = [a for a in args[:end] if a in GLOBAL_FLAGS]
        rest = [a for a in args[:end] if a not in GLOBAL_FLAGS] + args[end:]
        return super().parse_args(ctx, flags + rest)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list with each command's whole first sentence (click cuts at ~45 chars)."""
        rows = []
        for name in self.list_commands(ctx):
            command = self.get_command(ctx, name)
            if command is not None and not command.hidden:
                rows.append((name, command.get_short_help_str(limit=1000)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        target = COMMANDS.get(name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        return getattr(importlib.import_module(module_name), attr)

    def invoke(self, ctx: click.Context):
        from pipeline.engine.lock import Terminated
        from pipeline.errors import JumplabError

        try:
            return super().invoke(ctx)
        except JumplabError as err:
            click.echo(f"jumplab: error: {err}", err=True)
            ctx.exit(2)
        except KeyboardInterrupt:
            click.echo("jumplab: interrupted.", err=True)
            ctx.exit(130)
        except Terminated:
            click.echo("jumplab: terminated (SIGTERM).", err=True)
            ctx.exit(143)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="jumplab")
@click.option("-q", "--quiet", is_flag=True, help="Only errors on stderr (also after the command).")
@click.option(
    "-v", "--verbose", is_flag=True, help="Debug messages on stderr (also after the command)."
)
def cli(quiet: bool, verbose: bool) -> None:
    """jumplab: jump-landing analysis for self-paced treadmills.

    Reads Azure Kinect body tracking, Moticon insoles and treadmill belt logs (or one MCAP
    recording) and computes stiffness, stable domains, stability labels and joint torques.
    """
    level = logging.ERROR if quiet else logging.DEBUG if verbose else logging.INFO
    logger = logging.getLogger("jumplab")
    logger.setLevel(level)
    for old in [h for h in logger.handlers if getattr(h, "jumplab_stderr", False)]:
        logger.removeHandler(old)
    handler = logging.StreamHandler(sys.stderr)
    handler.jumplab_stderr = True
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter("%(message)s"))
    logger.addHandler(handler)
    ctx = click.get_current_context()
    ctx.obj = {"quiet": quiet, "verbose": verbose}


def main() -> None:
    """Console-script entry point."""
    cli(prog_name="jumplab")


if __name__ == "__main__":
    main()
