"""The ``trackmpc`` command.

One module per group of commands, each with a ``register(subparsers)`` function; this module
assembles them and owns error handling.  Bad input (an unknown scenario, invalid YAML, a wrong
field, an output folder that already holds results) ends with one clear line on stderr and exit
code 2, never a traceback.
"""

from __future__ import annotations

import logging
import sys

from trackmpc._version import __version__
from trackmpc.cli import (
    budget,
    calibration,
    campaigns,
    controllers,
    logs,
    ros,
    runs,
    schema,
    sets,
    tools,
    tune,
)
from trackmpc.cli.common import EXIT_USAGE, CliError, Parser

__all__ = ["build_parser", "main"]

#: The command modules, in the order their commands are listed by ``trackmpc --help``.
_COMMAND_MODULES = (
    runs,
    controllers,
    tools,
    campaigns,
    budget,
    calibration,
    tune,
    sets,
    schema,
    logs,
    ros,
)


def build_parser() -> Parser:
    """The argument parser of every ``trackmpc`` command."""
    p = Parser(
        prog="trackmpc",
        description="NMPC trajectory tracking for tracked agricultural vehicles "
        "(after Zeng et al., Agriculture 2026, 16(7), 816).",
    )
    p.add_argument("--version", action="version", version=f"trackmpc {__version__}")
    p.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="log library messages (INFO and above) on stderr, and show tracebacks",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for module in _COMMAND_MODULES:
        module.register(sub)
    return p


def _log_handler(verbose: bool) -> logging.Handler:
    """The CLI's log handler on stderr: INFO and above with ``-v``, else errors only.

    The level is the handler's, so libraries that set their own loggers' levels (Dask's
    ``distributed`` logs at INFO) print nothing below it.
    """
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(logging.INFO if verbose else logging.ERROR)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    return handler


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``trackmpc`` command; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    root = logging.getLogger()
    handler = _log_handler(args.verbose)
    root.addHandler(handler)
    level = root.level
    if args.verbose and (level == logging.NOTSET or level > logging.INFO):
        root.setLevel(logging.INFO)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        # every file is written atomically: what was written is complete, nothing is half
        print(
            "trackmpc: interrupted; the files already written are complete (where a command "
            "has --resume, it continues from them)",
            file=sys.stderr,
        )
        return 130
    except (CliError, ValueError, OSError) as exc:
        if args.verbose:
            raise
        text = str(exc).strip()
        message = text.splitlines()[0] if text else type(exc).__name__
        print(f"trackmpc: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        root.removeHandler(handler)
        root.setLevel(level)
