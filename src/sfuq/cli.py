"""The ``sfuq`` command line.

Each subcommand lives in :mod:`sfuq.commands.<name>_command` and provides ``register(subparsers)``,
which adds its parser and sets ``func`` to a callable taking the parsed arguments and returning
an exit status.

Exit status: 0 success; 2 a problem the user can fix (an :class:`sfuq.errors.SfuqError`: a file,
a key, an argument or a value outside its domain; or an operating-system error such as a missing
or unwritable path), reported on one line; 1 anything else, which is a bug in sfuq and is
reported as one; 130 interrupted. ``--debug`` shows the traceback in every case. A
MemoryError is left to Python (it is neither a bug nor bad input).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from . import __version__
from .errors import SfuqError

# Subcommands, in the order --help lists them.
COMMANDS = ("solve", "reproduce", "run", "priors", "report", "compare", "verify")

EXIT_USER_ERROR = 2
"""Exit status of a problem the user can fix (one-line message)."""
EXIT_BUG = 1
"""Exit status of an unexpected exception: a bug in sfuq."""


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and a one-line message on bad arguments: the option,
    what it may be and what was given (``--help`` shows the usage)."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {_one_line(message)}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser; with ``only``, just that command's (so that ``sfuq report``
    does not import the model's compiled kernel, which only ``solve`` needs to build its
    options)."""
    parser = _Parser(
        prog="sfuq",
        description=(
            "Monte Carlo uncertainty quantification of the spacefaring envelope: which planets "
            "let a civilization put a 1000 kg payload on an escape trajectory with chemical "
            "rockets (Som, IAU Symp. 404)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"sfuq {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS if only is None else (only,):
        importlib.import_module(f"sfuq.commands.{name}_command").register(sub)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The command named by ``argv`` when it is the first argument after the global flags."""
    for a in argv:
        if a in ("--debug",):
            continue
        return a if a in COMMANDS else None
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sfuq`` script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_of(argv))
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except BrokenPipeError:
        # the reader went away (``sfuq ... | head``): not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the final flush
        except OSError:
            pass
        return 0
    except (SfuqError, OSError) as exc:
        # a problem with the input or the environment that the user can fix
        if args.debug:
            raise
        print(f"sfuq {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f"sfuq {args.command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        raise  # the machine ran out of memory: neither a bug nor bad input; Python reports it
    except Exception as exc:  # noqa: BLE001 - anything else is ours to fix
        if args.debug:
            raise
        print(f"sfuq {args.command}: internal error: {type(exc).__name__}: {_one_line(exc)}\n"
              f"This is a bug in sfuq {__version__}, please report it with the command line; "
              "`sfuq --debug ...` shows the traceback.", file=sys.stderr)
        return EXIT_BUG
    return int(status or 0)


def _one_line(exc: BaseException) -> str:
    """The exception's message on one line."""
    lines = (line.strip() for line in str(exc).splitlines())
    return " ".join(line for line in lines if line) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
