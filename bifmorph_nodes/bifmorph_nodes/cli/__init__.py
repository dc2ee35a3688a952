"""``bifmorph``: the ROS-free command line over the numerical core.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser with ``func=run``. Errors in
the user's input exit with code 2 and a one-line message; a reader of the
output that leaves early (``bifmorph plan ... | head``) ends it quietly with 141,
as a shell filter killed by SIGPIPE does.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..core.validation import BifmorphError, ParameterError

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = ("boundary", "simulate", "identify", "paper", "bag", "demo", "campaign", "plan")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every available subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="bifmorph",
        description="Bifurcation-morphing damage detection: boundaries, simulation, "
                    "identification, bags and the paper's results.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bifmorph`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ParameterError as error:
        print(f"bifmorph {args.command}: error: {error}", file=sys.stderr)
        return 2
    except BifmorphError as error:
        print(f"bifmorph {args.command}: failed: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # stdout to /dev/null: the interpreter's last flush would fail on the pipe again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
