"""The ``cornerpipe`` command line: one module per subcommand (``detect``, ``simulate``,
``verilog``, ``ip``, ``synth``, ``report``, ``board``, ``evaluate``, ``track``), each with its
``add_parser`` and its ``run``, on top of :mod:`.options` (the parser, the argument types and
the shared options) and :mod:`.runner` (the run over images).

Every failure the user can cause (a bad option, an argument that names no file, a tool or an
extra that is missing) ends as one line on stderr and exit status 2; a picture that cannot be
used is that picture's failure (one line, exit status 1), and the other files of the same call
go on. The parameters are checked where the library checks them
(:func:`cornerpipe.spec.resolve_params`, :meth:`cornerpipe.gateware.ProcessorConfig.create`),
whose :class:`~cornerpipe.spec.ParameterError` names the parameter: :func:`main` says it in the
words of the command line (``max_width`` is ``--max-width``, or the option as it was typed).
"""

import enum
import os
import sys

__all__ = ["ExitStatus", "build_parser", "main"]


class ExitStatus(enum.IntEnum):
    """The exit statuses of ``cornerpipe``."""
    SUCCESS = 0
    #: The work went wrong: a picture that cannot be used, a simulation that differs from the
    #: golden model, a board that dropped keypoints, a timing not met, a report row without
    #: results.
    FAILURE = 1
    #: The user can fix it: a bad option or file, a missing tool or extra.
    USAGE = 2
    #: Ctrl-C (128 + SIGINT), and a run over images that SIGINT stopped.
    INTERRUPTED = 130
    #: The reader of standard output went away (128 + SIGPIPE).
    BROKEN_PIPE = 141
    #: Terminated (128 + SIGTERM), as ``board simulate`` ends, and a run over images that
    #: SIGTERM stopped.
    TERMINATED = 143


def build_parser():
    from importlib import metadata

    from . import board, detect, evaluate, ip, report, simulate, synth, track, verilog
    from .options import Parser, add_subcommands
    parser = Parser(prog="cornerpipe",
                    description="FAST corner detection: golden model, CPU path and FPGA "
                                "processor (Kraft, Schmidt, Kasinski 2008).")
    parser.add_argument("--version", action="version",
                        version=f"cornerpipe {metadata.version('cornerpipe')}")
    commands = add_subcommands(parser, "command", "COMMAND")
    for command in (detect, simulate, verilog, ip, synth, report, board, evaluate, track):
        command.add_parser(commands)
    return parser


def main(argv=None):
    from ..batch import SchedulerUnreachable
    from ..extras import MissingExtra
    from ..spec import ParameterError
    from ..tools import ToolError
    from .options import UsageError, spelled
    from .runner import error
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = None
    try:
        args = parser.parse_args(argv)
        return args.run(args)
    except (UsageError, ToolError, MissingExtra) as problem:
        error(str(problem))
        return ExitStatus.USAGE
    except ParameterError as problem:   # a library check: in the command line's words
        error(problem.worded(spelled(args, argv)))
        return ExitStatus.USAGE
    except ValueError as problem:
        error(str(problem))
        return ExitStatus.USAGE
    except BrokenPipeError:
        # The reader went away (`cornerpipe ... | head`): end quietly, and let Python's own
        # flush at exit find nothing to write.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return ExitStatus.BROKEN_PIPE
    except SchedulerUnreachable as problem:
        error(f"{spelled(args, argv)('scheduler')} {problem.address!r}: {problem.reason}")
        return ExitStatus.USAGE
    except OSError as problem:  # an output file that cannot be written, and the like
        error(f"{getattr(problem, 'filename', None) or ''}: {problem.strerror or problem}"
              .lstrip(": "))
        return ExitStatus.USAGE
    except KeyboardInterrupt:
        error("interrupted")
        return ExitStatus.INTERRUPTED
