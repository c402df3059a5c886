"""``cornerpipe report``: both presets synthesised for every target, and the lane runs, into
docs/results.md, its JSON and its plot."""

import argparse
import re
from pathlib import Path

from .. import spec
from . import ExitStatus
from .options import (
    UsageError,
    add_command,
    add_jobs_option,
    add_max_width_option,
    add_scheduler_option,
    add_seeds_option,
    positive_float,
    processor_config,
)
from .runner import check_outputs, progress, say


def add_parser(subparsers):
    add_command(subparsers, "report", run, "synthesise both presets for every target and write "
                "docs/results.md, docs/results.json and the plot docs/results.png", _arguments,
                ("hdl", "synth", "plot"))


def _arguments(parser):
    from ..synth import TARGETS
    from ..synth.report import DEFAULT_TIMEOUT_SECONDS, LANE_RUNS, PRESETS
    add_seeds_option(parser)
    parser.add_argument("--targets", type=target_list, default=tuple(TARGETS),
                        metavar="T,T,...",
                        help="the targets of the tables beside the paper's, or 'none' for "
                             f"the lane runs only (default {','.join(TARGETS)})")
    parser.add_argument("--presets", type=preset_list, default=PRESETS, metavar="P,P,...",
                        help="the presets of those tables (default "
                             f"{','.join(PRESETS)})")
    add_max_width_option(parser, "line buffer depth and frame size W x W")
    parser.add_argument("--lane-runs", type=lane_runs,
                        default=LANE_RUNS,
                        metavar="T:N:W[:TOP[:PRESET[:ROUTER[:PREFILTER[:gridK]]]]],...",
                        help="the runs with the keypoint list, target:lanes:max_width of the "
                             "processor, with :ip the IP core around it, with a preset "
                             "after the top (processor or ip) opencv instead of kraft2008, "
                             "after that nextpnr's router (router1, the default, or "
                             "router2), after that a prefilter (gauss3 or gauss5), and "
                             "after that gridK, the grid on the keypoint list with at most K "
                             "per cell; or "
                             "'none' (default "
                             + ",".join(run.argument for run in LANE_RUNS) + ")")
    parser.add_argument("--output", default="docs/results.md", metavar="FILE.md",
                        help="the Markdown report; the JSON and the PNG plot go beside it "
                             "(default %(default)s)")
    parser.add_argument("--reuse", metavar="FILE.json",
                        help="an earlier report's JSON (e.g. docs/results.json): take the "
                             "runs it records whose netlist, target, settings and tool "
                             "versions are unchanged instead of running them again (the "
                             "report says which rows were made for it)")
    group = parser.add_argument_group("runs")
    group.add_argument("--timeout", type=positive_float, default=DEFAULT_TIMEOUT_SECONDS,
                       metavar="SECONDS",
                       help="kill a placement run (one design, one seed) after this long; "
                            "its row says it timed out, and a rerun tries it again "
                            "(default %(default)s)")
    add_jobs_option(group, "placement runs", "; nextpnr uses one each")
    add_scheduler_option(group, "them", "the cornerpipe cache, where finished runs are kept")


def _known(text, known, kind):
    """The comma-separated names of ``text``, each one of ``known`` (a ``kind``)."""
    names = tuple(text.split(","))
    for name in names:
        if name not in known:
            raise argparse.ArgumentTypeError(f"unknown {kind} {name!r} (choose from "
                                             f"{', '.join(known)})")
    return names


def target_list(text):
    """target,target,... or 'none' (a report of its lane runs only)."""
    from ..synth import TARGETS
    return () if text == "none" else _known(text, TARGETS, "target")


def preset_list(text):
    """preset,preset,...: distinct presets, in the tables' order."""
    from ..synth.report import PRESETS
    names = _known(text, PRESETS, "preset")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected distinct presets, not {text!r}")
    return tuple(preset for preset in PRESETS if preset in names)


def lane_runs(text):
    """target:lanes:max_width[:top[:preset[:router[:prefilter[:gridK]]]]],... (or 'none'): the
    syntax here, the values in run."""
    from ..synth import ROUTERS, TARGETS, TOPS
    from ..synth.report import PRESETS, LaneRun
    if text == "none":
        return ()
    runs = []
    for part in text.split(","):
        fields = part.split(":")
        try:
            target, lanes, width, *rest = fields
            lanes, width = int(lanes), int(width)
            if len(rest) > 5:
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected target:lanes:max_width[:top[:preset[:router[:prefilter[:gridK]]]]] "
                f"such as ecp5-85k:8:1024, ice40-hx8k:1:512:ip or "
                f"ecp5-85k:8:1024:processor:opencv:router2, not {part!r}") from None
        top, preset, router, prefilter, grid = (
            *rest, *("", "", "", "", "")[len(rest):])
        # An empty field is its default, so that a later one can be given alone.
        top, preset = top or "processor", preset or spec.DEFAULT_PRESET
        if target not in TARGETS:
            raise argparse.ArgumentTypeError(f"unknown target {target!r} (choose from "
                                             f"{', '.join(TARGETS)})")
        if top not in TOPS:
            raise argparse.ArgumentTypeError(f"{part}: unknown top {top!r} (choose from "
                                             f"{', '.join(TOPS)})")
        if preset not in PRESETS:
            raise argparse.ArgumentTypeError(f"{part}: unknown preset {preset!r} (choose "
                                             f"from {', '.join(PRESETS)})")
        if router not in ("", *ROUTERS):
            raise argparse.ArgumentTypeError(f"{part}: unknown router {router!r} (choose "
                                             f"from {', '.join(ROUTERS)})")
        if prefilter not in ("", *spec.PREFILTERS):
            raise argparse.ArgumentTypeError(f"{part}: unknown prefilter {prefilter!r} "
                                             f"(choose from {', '.join(spec.PREFILTERS)})")
        found = re.fullmatch(r"grid([1-9][0-9]*)", grid)
        if grid and not found:
            raise argparse.ArgumentTypeError(f"{part}: expected gridK with K a positive "
                                             f"integer after the prefilter, not {grid!r}")
        runs.append(LaneRun(preset, target, lanes, width, top, router or None,
                            prefilter or None, int(found[1]) if found else 0))
    return tuple(runs)


def run(args):
    from ..synth import SynthResult
    from ..synth.report import (
        report_files,
        run_report,
        timed_out_note,
        unfinished_text,
        write_report,
    )
    processor_config(spec.resolve_options(spec.DEFAULT_PRESET), max_width=args.max_width,
                     max_height=args.max_width)
    for lane_run in args.lane_runs:
        processor_config(spec.resolve_options(lane_run.preset), max_width=lane_run.max_width,
                         max_height=lane_run.max_width, lanes=lane_run.lanes,
                         grid_max_per_cell=lane_run.grid_max_per_cell,
                         argument=f"--lane-runs: {lane_run.argument}")
    if args.output == "-":
        raise UsageError("--output needs a file: the report is a Markdown file with its JSON "
                         "and its plot beside it, not one stream")
    check_outputs([], {"--output": report_files(args.output)})
    reuse = None if args.reuse is None else _recorded(args.reuse)
    runs = ",".join(lane_run.argument for lane_run in args.lane_runs)
    # --jobs and --scheduler say where the runs go, not what they give: not in the command.
    command = (f"cornerpipe report --seeds {','.join(map(str, args.seeds))} --targets "
               f"{','.join(args.targets) or 'none'} --presets {','.join(args.presets)} "
               f"--max-width {args.max_width} --lane-runs {runs or 'none'} "
               f"--timeout {args.timeout:g}"
               + ("" if args.reuse is None else f" --reuse {args.reuse}")
               + f" --output {args.output}")
    outcomes, lane_outcomes = run_report(args.targets, args.seeds, args.max_width,
                                         args.lane_runs, presets=args.presets,
                                         timeout=args.timeout,
                                         jobs=args.jobs, scheduler=args.scheduler,
                                         reuse=reuse, progress=progress)
    _, document, plot = write_report(args.output, outcomes, command=command, seeds=args.seeds,
                                     timeout=args.timeout, lane_outcomes=lane_outcomes)
    for (preset, target), result in outcomes.items():
        if not isinstance(result, SynthResult):
            say(f"{preset} on {target}: {unfinished_text(result)}")
            continue
        fmax = "" if result.median_fmax_mhz is None else \
            f", {result.median_fmax_mhz:.1f} MHz, {result.frames_per_second:.0f} frames/s"
        say(f"{preset} on {target}: {result.resources.luts} LUTs, "
            f"{result.resources.flip_flops} flip-flops, {result.resources.block_rams} block "
            f"RAMs{fmax}{_note(timed_out_note(result))}")
    say(f"wrote {args.output}, {document} and {plot}", to_stderr=True)
    for lane_run, result in lane_outcomes.items():
        outcome = (unfinished_text(result) if not isinstance(result, SynthResult) else
                   f"{result.resources.luts} LUTs, {result.median_fmax_mhz:.1f} MHz, "
                   f"{result.mpixels_per_second:.0f} Mpixel/s{_note(timed_out_note(result))}")
        what = "the IP core" if lane_run.top == "ip" else lane_run.preset
        say(f"{what} on {lane_run.target}, {lane_run.lanes} pixels per clock, max_width "
            f"{lane_run.max_width}: {outcome}")
    # A lane count that does not fit its device is an answer of the report, not a failure;
    # a base row without results (failed, or timed out on every seed) is.
    return ExitStatus.FAILURE if any(not isinstance(result, SynthResult)
                                     for result in outcomes.values()) else ExitStatus.SUCCESS


def _recorded(path):
    """The runs the report JSON at ``path`` records (--reuse), or a UsageError that says
    why it cannot be read as one."""
    import json

    from ..synth.recorded import recorded_runs
    try:
        document = json.loads(Path(path).read_text())
        return recorded_runs(document)
    except OSError as problem:
        raise UsageError(f"argument --reuse: cannot read {path}: "
                         f"{problem.strerror or problem}") from None
    except (ValueError, KeyError, TypeError, AttributeError):
        raise UsageError(f"argument --reuse: {path} is not the JSON of a cornerpipe "
                         "report (docs/results.json)") from None


def _note(text):
    return f" ({text})" if text else ""


