"""``cornerpipe verilog``: the processor as one Verilog module."""

import sys

from ..files import write_text
from . import ExitStatus
from .options import (
    add_command,
    add_detection_options,
    add_grid_option,
    add_keypoints_option,
    add_lanes_option,
    add_max_height_option,
    add_max_width_option,
    add_name_option,
    options_from_args,
    processor_config,
)
from .runner import check_outputs, say


def add_parser(subparsers):
    add_command(subparsers, "verilog", run, "write the processor as Verilog", _arguments,
                ("hdl",))


def add_design_options(parser, name):
    """What ``verilog`` and ``ip`` generate: the detector options, the widest and tallest
    frame, the lanes, the Harris sums and the module's ``name`` (its default)."""
    add_detection_options(parser, threshold=False)
    add_max_width_option(parser)
    add_max_height_option(parser)
    add_lanes_option(parser)
    add_grid_option(parser)
    parser.add_argument("--harris", action="store_true",
                        help="the Harris sums a, b, c of each keypoint on the keypoint list "
                             "(needs it, and an NMS)")
    parser.add_argument("--orb", action="store_true",
                        help="ORB features on the keypoint list: each keypoint inside the "
                             "runtime edge with its orientation bin and descriptor "
                             "(implies --harris; see docs/spec.md)")
    add_name_option(parser, name)


def design_config(args, **structure):
    """(the detector options, the ProcessorConfig) of :func:`add_design_options`' options and
    the ``structure`` given, or a UsageError (a ParameterError for ``--name``)."""
    from ..ip import check_module_name
    options = options_from_args(args)
    check_module_name(args.name)
    return options, processor_config(options, max_width=args.max_width,
                                     max_height=args.max_height, lanes=args.lanes,
                                     grid_max_per_cell=args.grid_max_per_cell,
                                     harris=args.harris or args.orb, orb=args.orb,
                                     **structure)


def _arguments(parser):
    from ..gateware import TOP_NAME
    add_design_options(parser, TOP_NAME)
    parser.add_argument("--registered-rams", action="store_true",
                        help="a register behind the window's block RAM reads too (the "
                             "NMS's always have one), for ECP5")
    parser.add_argument("--ecp5-block-rams", action="store_true",
                        help="the line buffers in ECP5 DP16KD blocks, instantiated with their "
                             "output register (implies --registered-rams)")
    add_keypoints_option(parser)
    parser.add_argument("-o", "--output", required=True, metavar="FILE.v",
                        help="where to write it ('-' for stdout)")


def run(args):
    from amaranth.back import verilog

    from ..gateware import FastProcessor
    options, config = design_config(
        args, registered_rams=args.registered_rams or args.ecp5_block_rams,
        ecp5_block_rams=args.ecp5_block_rams, keypoints=args.keypoints)
    check_outputs([], {"--output": [args.output]})
    text = verilog.convert(FastProcessor(config), name=args.name)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        write_text(args.output, text)
    where = "standard output" if args.output == "-" else args.output
    say(f"wrote {where}: module {args.name}, max_width {args.max_width}, "
        f"{args.lanes} pixel(s) per clock, {options.describe()}"
        + (", ORB features" if args.orb else ""), to_stderr=True)
    return ExitStatus.SUCCESS
