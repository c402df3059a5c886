"""``cornerpipe ip``: the processor as an IP core's file set."""

from pathlib import Path

from . import ExitStatus
from .options import UsageError, add_command, positive_float
from .runner import output_problem, say
from .verilog import add_design_options, design_config


def add_parser(subparsers):
    add_command(subparsers, "ip", run, "write the processor as an IP core: AXI4-Stream and "
                "AXI4-Lite Verilog, a FuseSoC core with a lint and a sim target, SDC and XDC "
                "clock constraints, the register map as C, Python and Markdown", _arguments,
                ("hdl",))


def _arguments(parser):
    from ..gateware.axi import IP_NAME
    from ..ip import DEFAULT_CLOCK_MHZ
    add_design_options(parser, IP_NAME)
    parser.add_argument("--clock-mhz", type=positive_float, default=DEFAULT_CLOCK_MHZ,
                        metavar="F", help="aclk's frequency in the SDC and XDC constraints and "
                                          "the bench (default %(default)g)")
    parser.add_argument("-o", "--output", required=True, metavar="DIR",
                        help="the folder to write the files into")


def run(args):
    from ..ip import write_ip
    options, config = design_config(args)
    folder = Path(args.output)
    if args.output == "-" or (folder.exists() and not folder.is_dir()):
        raise UsageError(f"--output {args.output} must be a folder: the IP is a set of files")
    problem = None if folder.is_dir() else output_problem(folder)
    if problem:
        raise UsageError(f"--output {args.output} {problem}")
    paths = write_ip(config, args.output, name=args.name, clock_mhz=args.clock_mhz)
    say(f"wrote {len(paths)} files to {args.output}: module {args.name}, max_width "
        f"{args.max_width}, max_height {args.max_height}, {args.lanes} pixel(s) per clock, "
        f"{options.describe()}{', ORB features' if args.orb else ''}, aclk "
        f"{args.clock_mhz:g} MHz", to_stderr=True)
    return ExitStatus.SUCCESS
