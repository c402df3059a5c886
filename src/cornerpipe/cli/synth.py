"""``cornerpipe synth``: the processor synthesised (and placed and routed) for an FPGA, its
resources, Fmax and frame rate."""

import argparse

from ..files import json_text, write_json
from . import ExitStatus
from .options import (
    UsageError,
    add_command,
    add_detection_options,
    add_grid_option,
    add_json_option,
    add_keypoints_option,
    add_lanes_option,
    add_max_height_option,
    add_max_width_option,
    add_seeds_option,
    options_from_args,
    positive_float,
    processor_config,
)
from .runner import check_outputs, progress, say


def add_parser(subparsers):
    add_command(subparsers, "synth", run, "synthesise (and place and route) the processor for "
                "an FPGA and report its resources, Fmax and frame rate", _arguments,
                ("hdl", "synth"))


def _arguments(parser):
    from ..synth import ECP5_SPEEDS, TARGETS, TOPS
    parser.add_argument("--target", required=True, choices=TARGETS, metavar="T",
                        help=f"one of {', '.join(TARGETS)}")
    parser.add_argument("--top", choices=TOPS, default=TOPS[0],
                        help="the bare processor (the default) or the IP core around it "
                             "(AXI4-Stream, AXI4-Lite registers, irq)")
    add_max_width_option(parser, "line buffer depth, and the simulated frame's width")
    add_max_height_option(parser, "the tallest frame, and the simulated frame's height",
                          default=None, default_text="the width")
    add_detection_options(parser, threshold=False)
    add_lanes_option(parser)
    add_keypoints_option(parser)
    add_grid_option(parser)
    parser.add_argument("--registered-rams", action=argparse.BooleanOptionalAction,
                        help="a register behind the window's block RAM reads too, the NMS's "
                             "always have one (default: on for the ECP5 targets, where it is "
                             "the DP16KD blocks' output register; off for the others)")
    group = parser.add_argument_group("tools")
    add_seeds_option(group)
    group.add_argument("--speed", type=int, choices=ECP5_SPEEDS, metavar="G",
                       help=f"ECP5 speed grade, {', '.join(map(str, ECP5_SPEEDS))} (default "
                            f"{max(ECP5_SPEEDS)}, the fastest)")
    group.add_argument("--freq", type=positive_float, metavar="MHZ",
                       help="nextpnr's frequency goal (default: per target)")
    group.add_argument("--work-dir", metavar="DIR",
                       help="run the tools here (default: under the cornerpipe cache)")
    add_json_option(parser)


def run(args):
    from ..synth import TARGETS, format_result, synthesize
    options = options_from_args(args)
    if args.speed is not None and TARGETS[args.target].nextpnr != "ecp5":
        raise UsageError(f"--speed applies to the ECP5 targets only, not {args.target}")
    if args.top == "ip" and not args.keypoints:
        raise UsageError("--top ip always has the keypoint stream: drop --no-keypoints")
    if args.grid_max_per_cell and not args.keypoints:
        raise UsageError("--grid-max-per-cell selects from the keypoint list: drop "
                         "--no-keypoints")
    if args.freq is not None and not TARGETS[args.target].placed:
        raise UsageError(f"--freq applies to the placed targets only (iCE40, ECP5), not "
                         f"{args.target}")
    max_height = args.max_width if args.max_height is None else args.max_height
    processor_config(options, max_width=args.max_width, max_height=max_height,
                     lanes=args.lanes, keypoints=args.keypoints,
                     grid_max_per_cell=args.grid_max_per_cell)
    check_outputs([], {"--json": [args.json] if args.json else []})
    result = synthesize(args.target, max_width=args.max_width, max_height=max_height,
                        options=options, lanes=args.lanes,
                        registered_rams=args.registered_rams, keypoints=args.keypoints,
                        seeds=args.seeds, speed=args.speed, goal_mhz=args.freq,
                        work_dir=args.work_dir, top=args.top,
                        grid_max_per_cell=args.grid_max_per_cell,
                        progress=progress)
    for line in format_result(result):
        say(line, to_stderr=args.json == "-")
    if args.json == "-":
        print(json_text(result.to_dict()), end="")
    elif args.json is not None:
        write_json(args.json, result.to_dict())
    return ExitStatus.SUCCESS
