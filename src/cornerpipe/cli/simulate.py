"""``cornerpipe simulate``: images through the FPGA processor in a simulator, checked against
the golden model."""

import functools

import numpy as np

from ..extras import need
from . import runner
from .options import (
    UsageError,
    add_command,
    add_detection_options,
    add_image_options,
    add_lanes_option,
    add_mask_option,
    add_max_width_option,
    mask_from_args,
    option_name,
    params_from_args,
    positive_float,
    probability,
    processor_config,
)


def add_parser(subparsers):
    parser = add_command(subparsers, "simulate", run, "stream images through the FPGA "
                         "processor in a simulator and check it against the golden model",
                         _arguments, ("hdl",))
    parser.epilog = runner.EXIT_STATUSES


def _arguments(parser):
    from ..sim import SIMULATORS
    add_image_options(parser)
    add_detection_options(parser)
    add_mask_option(parser)
    group = parser.add_argument_group("simulation")
    group.add_argument("--simulator", choices=SIMULATORS, default=SIMULATORS[0],
                       help="default %(default)s")
    group.add_argument("--stalls", type=probability, default=0.0, metavar="P",
                       help="chance per cycle of an input gap and of an output stall "
                            "(default %(default)s)")
    group.add_argument("--seed", type=int, default=0,
                       help="seed for the stalls (default %(default)s)")
    add_max_width_option(group, "generate the processor for this width", default=None,
                         default_text="fits the image")
    add_lanes_option(group)
    group.add_argument("--harris", action="store_true",
                       help="generate the processor with the Harris sums on its keypoint list, "
                            "and check the responses from them against the model's")
    group.add_argument("--clock-mhz", type=positive_float, default=130.0, metavar="F",
                       help="clock for the frames/s figure (default %(default)g, the paper's)")
    group.add_argument("--vcd", metavar="FILE.vcd",
                       help="write a waveform of the simulation (one file per image)")


def run(args):
    if args.simulator == "verilator":
        need("sim")
    params = params_from_args(args)
    if args.max_width is not None:
        # The processor's own checks, before any image is read.
        processor_config(params.options, max_width=args.max_width, lanes=args.lanes,
                         harris=args.harris)
    if args.vcd == "-":
        raise UsageError("--vcd needs a file: a waveform does not go to standard output")
    task = functools.partial(_task, params=params, mask=mask_from_args(args), args=args,
                             progress=runner.progress)

    def summary(outcome):
        info = outcome.info
        result, corners = info["result"], outcome.corners
        verdict = ("matches the golden model on every pixel" if not info["mismatches"]
                   else f"DIFFERS from the golden model on {info['mismatches']} pixels")
        verdict += (", and so does its keypoint list" if info["keypoints_match"]
                    else ", but its keypoint list DIFFERS from the model's corners")
        frames_per_second = args.clock_mhz * 1e6 / result.cycles
        yield (f"{outcome.name}: {corners.width} x {corners.height}, {params.describe()}: "
               f"{len(corners)} corners, {result.cycles} cycles per frame "
               f"({frames_per_second:.0f} frames/s at {args.clock_mhz:g} MHz) in "
               f"{result.simulator} (max_width {result.max_width}, {result.lanes} pixel(s) "
               f"per clock); {verdict}")

    return runner.run_on_images(args, task, summary,
                                per_image_outputs={"--vcd": args.vcd} if args.vcd else None)


def _task(work, *, params, mask, args, progress):
    from ..detect import corner_maps
    from ..model import reference_harris
    from ..sim import HardwareError, simulate
    from ..spec import ParameterError
    item, paths = work
    image, unusable = runner.read(item, args.from_16_bit)
    if unusable:
        return unusable
    problem = None
    try:
        result = simulate(image.pixels, params, simulator=args.simulator, stalls=args.stalls,
                          seed=args.seed, max_width=args.max_width, lanes=args.lanes,
                          vcd=paths.get("--vcd"), progress=progress, mask=mask,
                          harris=args.harris)
    except ParameterError as error:   # the image's size or the mask's, in the command line's words
        problem = error.worded(option_name)
    except ValueError as error:
        problem = str(error)
    except HardwareError as error:
        return runner.Outcome(image.name, note=image.note,
                              failure=f"{image.name}: the processor broke the stream "
                                      f"contract: {error}")
    if problem is not None:
        return runner.Outcome(image.name, note=image.note, failure=f"{image.name}: {problem}")
    model = corner_maps(image.pixels, params, mask=mask)
    mismatches = int(np.count_nonzero((result.maps.corner != model.corner)
                                      | (result.maps.score != model.score)
                                      | (result.maps.candidate != model.candidate)))
    listed = model.corners()
    if args.harris:
        listed = reference_harris(image.pixels, listed)
    keypoints_match = result.corners == listed
    outcome = runner.Outcome(image.name, result.corners, {
        "result": result, "mismatches": mismatches, "keypoints_match": keypoints_match},
        image.note)
    outcome.info["failed"] = bool(mismatches) or not keypoints_match  # the summary says how
    outcome.extra["simulation"] = {
        "simulator": result.simulator, "cycles": result.cycles, "lanes": result.lanes,
        "max_width": result.max_width, "stalls": args.stalls, "seed": args.seed,
        "mismatched_pixels": mismatches, "keypoints_match": keypoints_match,
        "matches": not mismatches and keypoints_match}
    return runner.with_texts(runner.with_overlay(outcome, image, paths.get("--overlay")),
                             runner.output_formats(args))
