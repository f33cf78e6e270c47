"""The ``ovde`` command line: ``ovde train | table | plot | inspect ...`` (docs/runs.md).

Each subcommand is a module of ``ovde.commands`` with ``add_parser(subparsers)`` and
``main(args) -> int``; building the parsers imports no torch, so ``--help`` is fast. Errors
print one line, ``ovde: error: ...``, on stderr and exit 2 (bad input), 3 (training went
non-finite); SIGINT/SIGTERM/SIGHUP write a checkpoint and exit 130/143/129. Any OSError
(a run directory whose parent is a file, a read-only or full file system, a name too long,
a dangling symlink, ...) is one line naming the file, exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence

from ovde.config import ConfigError

EXIT_BAD_INPUT = 2
EXIT_NONFINITE = 3

COMMANDS: tuple[str, ...] = ("train", "sweep", "table", "plot", "inspect", "eval", "export")
"""The subcommands, each the module ``ovde.commands.<name>``."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ovde", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"ovde.commands.{name}").add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from ovde.errors import CheckpointError, NonFiniteError, RunError, RunInterrupted

    args = build_parser().parse_args(argv)
    try:
        return int(importlib.import_module(f"ovde.commands.{args.command}").main(args))
    except (ConfigError, RunError, CheckpointError) as exc:
        print(f"ovde: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except NonFiniteError as exc:
        print(f"ovde: error: {exc}", file=sys.stderr)
        return EXIT_NONFINITE
    except RunInterrupted as exc:
        print(f"ovde: {exc}", file=sys.stderr)
        return 128 + int(exc.signum if exc.signum in (signal.SIGINT, signal.SIGTERM,
                                                      signal.SIGHUP) else signal.SIGINT)
    except OSError as exc:  # the file system refused: one line naming the file, nothing lost
        print(f"ovde: error: {os_error_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # Ctrl-C before a run's own handler is installed (start-up)
        print(f"ovde: interrupted during start-up of ovde {args.command}, before its first "
              "training step", file=sys.stderr)
        return 128 + signal.SIGINT


def os_error_line(exc: OSError) -> str:
    """``<file>: <reason>`` for an OSError (both files of a rename; the errno's name when
    the error has no text)."""
    import errno

    reason = exc.strerror or (errno.errorcode.get(exc.errno or 0) if exc.errno else None) \
        or str(exc) or type(exc).__name__
    files = [str(f) for f in (exc.filename, exc.filename2) if f is not None]
    return f"{' -> '.join(files)}: {reason}" if files else f"{reason}"


if __name__ == "__main__":
    raise SystemExit(main())
