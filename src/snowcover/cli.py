"""The command line: ``snowcover render | demo | export | view | bench | dataset | validate | animate``.

The dispatch table is ``snowcover.commands.COMMANDS``: each command a module (its options
and its run), imported there by name; this builds the parser from them and runs the one
asked for. Every failure a
user can cause (a SnowcoverError) is one line on stderr and exit status 2; ``--debug``
shows the traceback instead. Ctrl-C and SIGTERM unwind, so nothing half-written is kept.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from .commands import COMMANDS
from .commands.common import EXIT_USER_ERROR, start_clock
from .errors import SnowcoverError

#: Exit statuses when stopped by Ctrl-C (SIGINT) or SIGTERM: 128 + the signal's number.
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143
#: Options whose value may begin with a minus sign (a wind towards -x: --snow-dir -1,-1,0),
#: which argparse would otherwise take for an option.
SIGNED_VALUE_OPTIONS = ("--snow-dir", "--size", "--sizes", "--origin", "--up")

__all__ = ["main", "build_parser", "EXIT_USER_ERROR", "EXIT_INTERRUPTED", "EXIT_TERMINATED"]


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so temporary outputs are removed."""


def _join_signed_values(argv: list[str]) -> list[str]:
    """``--snow-dir -1,-1,0`` -> ``--snow-dir=-1,-1,0`` (argparse reads the latter)."""
    out, i = [], 0
    while i < len(argv):
        value = argv[i + 1] if i + 1 < len(argv) else ""
        if argv[i] in SIGNED_VALUE_OPTIONS and value[:1] == "-" and (value[1:2].isdigit() or value[1:2] == "."):
            out.append(f"{argv[i]}={value}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line like every other error."""

    def error(self, message):
        where = "" if self.prog == "snowcover" else f"{self.prog.removeprefix('snowcover ')}: "
        self.exit(EXIT_USER_ERROR, f"snowcover: error: {where}{message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from ._version import __version__

    parser = _Parser(prog="snowcover", description="Accumulated snow for any 3D scene.")
    parser.add_argument("--version", action="version", version=f"snowcover {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    # --debug is taken after the command too (snowcover render x.obj --debug); SUPPRESS
    # keeps a subcommand from resetting what was given before it
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of a failure (exit status still 2)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, command in COMMANDS.items():
        command.add_arguments(sub.add_parser(name, help=command.HELP, parents=[common]))
    return parser


def main(argv=None) -> int:
    import signal
    import traceback

    start_clock()
    parser = build_parser()
    args = parser.parse_args(_join_signed_values(list(sys.argv[1:] if argv is None else argv)))

    def show_warning(message, category, filename, lineno, file=None, line=None):
        print(f"snowcover: warning: {message}", file=sys.stderr)

    warnings.showwarning = show_warning

    def on_sigterm(signum, frame):
        raise Terminated()

    installed = _main_thread()
    if installed:
        previous = signal.getsignal(signal.SIGTERM)  # None: set outside Python
        signal.signal(signal.SIGTERM, on_sigterm)
    try:
        status = COMMANDS[args.command].run(args)
        if status:
            return status
    except SnowcoverError as e:
        if args.debug:
            traceback.print_exc()
        print(f"snowcover: error: {str(e).strip()}", file=sys.stderr)
        return EXIT_USER_ERROR
    except (KeyboardInterrupt, Terminated) as e:
        if args.debug:
            traceback.print_exc()
        stopped = isinstance(e, Terminated)
        print(f"snowcover: {'stopped by SIGTERM' if stopped else 'interrupted'}; nothing half-written was kept",
              file=sys.stderr)
        return EXIT_TERMINATED if stopped else EXIT_INTERRUPTED
    finally:
        if installed:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
    return 0


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":
    sys.exit(main())
