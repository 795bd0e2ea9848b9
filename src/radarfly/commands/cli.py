"""The ``radarfly`` command line: check, plan, fly, compare, paper, campaign, tune, export and serve.

Each sub-command lives in ``radarfly/commands/<name>.py`` with ``register(subparsers)`` (adds its parser and
sets ``func``) so the commands can grow independently. User errors print one line and exit non-zero with no
traceback: 2 for invalid input (:class:`ScenarioError`), 1 for a mission that could not be done.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from radarfly import __version__
from radarfly.errors import PlanningError, RadarflyError, ScenarioError

COMMANDS = ("check", "plan", "fly", "compare", "paper", "campaign", "tune", "export", "serve")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="radarfly", description="Plan and fly radar-avoidant quadrotor missions in simulation."
    )
    parser.add_argument("--version", action="version", version=f"radarfly {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        modname = f"radarfly.commands.{name}"
        if importlib.util.find_spec(modname) is None:
            continue  # a command that has not been built yet
        importlib.import_module(modname).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ScenarioError as exc:
        print(f"radarfly: invalid scenario: {exc}", file=sys.stderr)
        return 2
    except PlanningError as exc:
        print(f"radarfly: planning failed: {exc}", file=sys.stderr)
        return 1
    except RadarflyError as exc:
        print(f"radarfly: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("radarfly: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
