"""The ``cornerpipe`` command line.

Every failure the user can cause (a bad option, a bad file, a tool that is missing) ends as one
line on stderr and exit status 2; a bad file does not stop the other files of the same call.
The parameters are checked where the library checks them (:func:`cornerpipe.spec.resolve_params`,
:meth:`cornerpipe.gateware.ProcessorConfig.create`); this module only words their messages
in the command line's option names.
"""

import argparse
import functools
import itertools
import os
import re
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import spec
from .batch import SchedulerUnreachable, connect, default_jobs, ordered_map
from .files import (
    CsvWriter,
    JsonLinesWriter,
    JsonListWriter,
    csv_text,
    json_line,
    json_text,
    write_json,
    write_text,
)
from .images import FROM_16_BIT, ImageError, write_overlay
from .inputs import expand, load, parse_frames
from .results import CSV_HEADER, JSON_SCHEMA
from .tools import ToolError

EXIT_USAGE = 2
#: A Verilog (and SystemVerilog) simple identifier.
VERILOG_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_$]*")


class UsageError(Exception):
    """Reported as ``cornerpipe: error: <message>`` with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


#: The library's parameter names and the options that set them.
_OPTION_NAMES = {"arc_length": "--arc-length", "nms_ties": "--nms-ties",
                 "max_width": "--max-width", "max_height": "--max-height", "lanes": "--lanes",
                 "from_16_bit": "--from-16-bit", "max_corners": "--max-corners"}


#: Parameters whose names are common words: replaced only where a message starts with them.
_LEADING_NAMES = {"threshold": "--threshold", "score": "--score", "nms": "--nms",
                  "preset": "--preset"}
#: Each option's destination and how this call's command line spelled it ("-t", "--thr").
_typed = {}


def _remember_typed(parser, argv):
    """Note how ``argv`` spells each option it gives, so that messages use the same words."""
    _typed.clear()
    spellings = {}
    for each in (parser, *parser.commands.values()):
        for action in each._actions:
            for option in action.option_strings:
                spellings.setdefault(option, action.dest)
    for token in argv:
        if not token.startswith("-") or token == "-":
            continue
        option = token.split("=", 1)[0]
        matches = [spelled for spelled in spellings if spelled == option] or [
            spelled for spelled in spellings if option.startswith("--")
            and spelled.startswith(option)]
        if len({spellings[spelled] for spelled in matches}) == 1:
            _typed[spellings[matches[0]]] = option


def _option_names(message):
    """A message of the library's checks in the words of the command line (the options as
    the user typed them)."""
    message = re.sub(r"\b(" + "|".join(_OPTION_NAMES) + r")\b",
                     lambda match: _typed.get(match[1], _OPTION_NAMES[match[1]]), message)
    return re.sub(r"^(" + "|".join(_LEADING_NAMES) + r")\b",
                  lambda match: _typed.get(match[1], _LEADING_NAMES[match[1]]), message)


def params_from_args(args):
    options = options_from_args(args)
    try:
        return spec.resolve_params(args.threshold, **options.to_dict())
    except (TypeError, ValueError) as error:
        raise UsageError(_option_names(str(error))) from None


def options_from_args(args):
    try:
        return spec.resolve_options(args.preset, arc_length=args.arc_length, score=args.score,
                                    nms=args.nms, nms_ties=args.nms_ties)
    except (TypeError, ValueError) as error:
        raise UsageError(_option_names(str(error))) from None


def processor_config(options, *, argument=None, **parameters):
    """The :class:`~cornerpipe.gateware.ProcessorConfig` for the options given, or a
    UsageError in the command line's words; or, for parameters that came in the value of one
    ``argument`` ("--lane-runs ecp5-85k:8:1024"), in the library's words after that."""
    from .gateware import ProcessorConfig
    try:
        return ProcessorConfig.create(**parameters, **options.to_dict())
    except ValueError as problem:
        message = _option_names(str(problem)) if argument is None else \
            f"argument {argument}: {problem}"
        raise UsageError(message) from None


def _number(text, convert, accept, expected):
    """An option's number: ``convert(text)`` if ``accept`` takes it, else an argparse error
    saying what was ``expected``."""
    try:
        value = convert(text)
    except ValueError:
        value = None
    if value is None or not accept(value):
        raise argparse.ArgumentTypeError(f"expected {expected}, not {text!r}")
    return value


def _positive_int(text):
    return _number(text, int, lambda value: value >= 1, "a positive integer")


def _positive_float(text):
    return _number(text, float, lambda value: value > 0.0, "a positive number")


def _probability(text):
    return _number(text, float, lambda value: 0.0 <= value < 1.0, "a probability in [0, 1)")


def _image_label(name):
    """The part of an image's name that goes into its overlay's or waveform's file name:
    ``dir/v.gif#3`` gives ``v-3``."""
    base, mark, frame = name.rpartition("#")
    if mark and frame.isdigit():
        return f"{Path(base).stem}-{frame}"
    return Path(name).stem


def per_image_paths(template, names):
    """One output file per image: the given name for one image, ``stem-<image>`` for several."""
    template = Path(template)
    if len(names) == 1:
        return [template]
    paths, seen = [], set()
    for index, name in enumerate(names):
        label = _image_label(name)
        path = template.with_name(f"{template.stem}-{label}{template.suffix}")
        if path in seen:
            path = template.with_name(f"{template.stem}-{index}-{label}{template.suffix}")
        seen.add(path)
        paths.append(path)
    return paths


def _output_problem(path):
    """Why ``path`` cannot be written (None if it can): checked before any work, so that a
    run does not end with results it cannot keep."""
    if path.is_dir():
        return "is a directory"
    if path.exists():
        return None if os.access(path, os.W_OK) else "is not writable"
    folder = path.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        return f"cannot be made: {folder} is not a directory"
    return None if os.access(folder, os.W_OK | os.X_OK) else f"cannot be made in {folder}"


def _picture_extension_problem(path):
    from PIL import Image
    extension = path.suffix.lower()
    formats = Image.registered_extensions()
    if extension in formats and formats[extension] in Image.SAVE:
        return None
    known = ", ".join(sorted(ext for ext, fmt in formats.items()
                             if fmt in ("PNG", "JPEG", "TIFF", "BMP", "WEBP")))
    return (f"has no picture extension Pillow can write ({extension or 'none'}); use one of "
            f"{known}")


def check_outputs(inputs, outputs, pictures=()):
    """Refuse, before any work: two outputs to standard output, an output that is one of the
    ``inputs`` or another output, and one that cannot be written. ``outputs`` maps each
    option (as typed) to its paths; the options in ``pictures`` write pictures."""
    to_stdout = [option for option, paths in outputs.items() if "-" in map(str, paths)]
    if len(to_stdout) > 1:
        raise UsageError(f"{' and '.join(to_stdout)} both write to standard output ('-'); "
                         "give all but one of them a file")
    taken = {Path(name).resolve(): "an input image" for name in inputs}
    for option, paths in outputs.items():
        for path in map(Path, paths):
            if str(path) == "-":
                continue
            where = path.resolve()
            if where in taken:
                raise UsageError(f"{option} {path} is {taken[where]}: it would be "
                                 "overwritten")
            taken[where] = f"also written by {option}"
            problem = _output_problem(path) or (
                _picture_extension_problem(path) if option in pictures else None)
            if problem:
                raise UsageError(f"{option} {path} {problem}")


def _say(message, to_stderr=False):
    stream = sys.stderr if to_stderr else sys.stdout
    if _Feedback.bar is not None:
        _Feedback.bar.write(message, file=stream)
        stream.flush()
    else:
        print(message, file=stream, flush=True)


def error(message):
    _say(f"cornerpipe: error: {message}", to_stderr=True)


def _stderr_is_terminal():
    return sys.stderr.isatty()


class _Feedback:
    """What a run says besides its results: notes and summaries (unless --quiet), and a
    progress bar on a terminal's stderr for more than one image."""
    bar = None   # the one progress bar of the process, while a batch runs

    def __init__(self, quiet, to_stderr):
        self.quiet, self.to_stderr = quiet, to_stderr

    def note(self, message):
        if not self.quiet:
            _say(message, to_stderr=True)

    def summary(self, message):
        if not self.quiet:
            _say(message, to_stderr=self.to_stderr)

    def start(self, total, unit="image"):
        if total > 1 and not self.quiet and _stderr_is_terminal():
            from tqdm import tqdm
            _Feedback.bar = tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True,
                                 smoothing=0.1)

    def advance(self):
        if _Feedback.bar is not None:
            _Feedback.bar.update(1)

    def stop(self):
        if _Feedback.bar is not None:
            _Feedback.bar.close()
            _Feedback.bar = None


@dataclass
class _Outcome:
    """What the work on one image gives back to the loop that writes the results."""
    name: str
    corners: object = None
    info: dict = field(default_factory=dict)
    note: str = ""
    problem: str | None = None   # the image could not be used: one error line, exit 2
    failure: str | None = None   # the work went wrong: one error line, exit 1
    extra: dict = field(default_factory=dict)   # more of the image's JSON record
    texts: dict = field(default_factory=dict)   # "csv", "record": what the writers append


def _texts(outcome, formats):
    """``outcome`` with the text of its CSV rows and JSON record, for those of ``formats``
    asked for: made by the task, so that the work of many corners runs in parallel."""
    corners = outcome.corners
    if corners is not None:
        if "csv" in formats:
            outcome.texts["csv"] = csv_text(zip(itertools.repeat(outcome.name),
                                                corners.x.tolist(), corners.y.tolist(),
                                                corners.score.tolist()))
        if "record" in formats:
            outcome.texts["record"] = json_line({**corners.to_dict(outcome.name),
                                                 **outcome.extra})
    return outcome


def _detect_task(work, *, params, backend, max_corners, from_16_bit, formats):
    """Load, detect and (for ``--overlay``) draw one image: what runs on a thread or a Dask
    worker. ``work`` is an (Item, {option: path}) pair."""
    from .detect import detect
    item, paths = work
    try:
        image = load(item, from_16_bit, option="--from-16-bit")
    except ImageError as problem:
        return _Outcome(item.name, problem=str(problem))
    start = time.perf_counter()
    corners = detect(image.pixels, params.threshold, preset=params.preset,
                     arc_length=params.arc_length, score=params.score, nms=params.nms,
                     nms_ties=params.nms_ties, backend=backend, max_corners=max_corners)
    seconds = time.perf_counter() - start
    return _texts(_with_overlay(_Outcome(image.name, corners, {"seconds": seconds},
                                         image.note), image, paths.get("--overlay")), formats)


def _with_overlay(outcome, image, overlay):
    """``outcome``, after writing its overlay (if asked for) or saying why that failed."""
    if overlay is not None:
        try:
            write_overlay(overlay, image.pixels, outcome.corners)
        except OSError as problem:
            outcome.problem = f"--overlay {overlay}: {problem.strerror or problem}"
    return outcome


def _interrupt_flag():
    """An Event set by the first Ctrl-C (the second raises KeyboardInterrupt as usual), and
    a function that puts the old handler back."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        return stop, lambda: None

    def handler(signum, frame):
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    previous = signal.signal(signal.SIGINT, handler)
    return stop, lambda: signal.signal(signal.SIGINT, previous)


def output_formats(args):
    """The texts a task makes for the writers: "csv" for --csv, "record" for --json/--jsonl."""
    return {kind for kind, asked in (("csv", args.csv), ("record", args.json or args.jsonl))
            if asked}


def run_on_images(args, task, summary_lines, *, per_image_outputs=None, jobs=1,
                  scheduler=None):
    """Run ``task((item, paths))`` on every image the arguments name, through the batch
    engine, and write each result as it comes, in input order.

    ``task`` returns an :class:`_Outcome` with the texts of :func:`output_formats`. ``paths``
    maps --overlay and the options in ``per_image_outputs`` (option -> template, such as
    --vcd) to the image's own file, all of them checked before any work. Returns the exit
    status: 130 when interrupted (with every image finished before written, and the files
    complete), else 2 when some image could not be used, else 1 when some task failed, else 0.
    """
    stdout_busy = "-" in (args.json, args.csv, args.jsonl)
    feedback = _Feedback(args.quiet, to_stderr=stdout_busy)
    sources = expand(args.images, recursive=args.recursive, frames=args.frames,
                     stdin=sys.stdin.buffer if "-" in args.images else None)
    if not args.images:
        feedback.note("no image given: using the built-in default, scikit-image's 512 x 512 "
                      "'camera'")
    total = sum(source.count for source in sources)
    templates = dict(per_image_outputs or {})
    if args.overlay:
        templates["--overlay"] = args.overlay
    names = [name for source in sources for name in source.names()] if templates else []
    paths = {option: per_image_paths(template, names) for option, template in templates.items()}
    outputs = {option: [value] if value else [] for option, value in
               (("--json", args.json), ("--jsonl", args.jsonl), ("--csv", args.csv))}
    outputs.update(paths)
    check_outputs([source.path for source in sources if source.path is not None], outputs,
                  pictures=("--overlay",))
    if scheduler is None:
        return _run_and_write(args, task, summary_lines, sources, paths, total, feedback,
                              jobs=jobs)
    # The cluster is reached before any output is opened: an address that leads nowhere
    # must not cost the results an earlier run left in those files.
    with connect(scheduler) as client:
        return _run_and_write(args, task, summary_lines, sources, paths, total, feedback,
                              scheduler=client)


def _run_and_write(args, task, summary_lines, sources, paths, total, feedback, *, jobs=1,
                   scheduler=None):
    """:func:`run_on_images` once its outputs are checked: open them, run, write."""
    writers = []
    try:
        if args.csv:
            writers.append(("csv", CsvWriter(args.csv, CSV_HEADER)))
        if args.jsonl:
            writers.append(("record", JsonLinesWriter(args.jsonl)))
        if args.json:
            writers.append(("record", JsonListWriter(args.json, {"schema": JSON_SCHEMA},
                                                     "images")))
    except BaseException:
        for _, writer in writers:
            writer.close()
        raise
    items = (item for source in sources for item in source.items())
    work = ((item, {option: each[index] for option, each in paths.items()})
            for index, item in enumerate(items))
    status, done = 0, 0
    stop, restore = _interrupt_flag()
    feedback.start(total)
    try:
        for outcome in ordered_map(task, work, jobs=jobs, scheduler=scheduler):
            if outcome.corners is not None:
                for kind, writer in writers:
                    writer.add(outcome.texts[kind])
            if outcome.note:
                feedback.note(f"{outcome.name}: {outcome.note}")
            if outcome.problem is not None:
                error(outcome.problem)
                status = EXIT_USAGE
            if outcome.failure is not None:
                error(outcome.failure)
            if outcome.failure is not None or outcome.info.get("failed"):
                status = max(status, 1)
            if outcome.corners is not None:
                for line in summary_lines(outcome):
                    feedback.summary(line)
            done += 1
            feedback.advance()
            if stop.is_set():
                break
    except KeyboardInterrupt:
        stop.set()
    finally:
        restore()
        feedback.stop()
        for _, writer in writers:
            writer.close()
    if stop.is_set():
        error(f"interrupted after {done} of {total} images")
        return 130
    return status


def _warm_up_cpu(feedback):
    """Load the CPU kernel, or compile it (once per machine, some 15 s), saying so first when
    it is to be compiled (or, when numba's cache cannot tell, once it takes long enough to be
    noticed)."""
    from .cpu import cache_state, compiled_before, warm_up
    announced = threading.Event()

    def announce():
        announced.set()
        feedback.note("compiling the CPU kernel (once per machine; about 15 s)...")

    cached = compiled_before()
    timer = threading.Timer(0 if cached is False else 1.5, announce)
    if not cached:
        timer.start()
    try:
        seconds = warm_up()
    finally:
        timer.cancel()
    where, loaded = cache_state()
    if announced.is_set() and not loaded:
        feedback.note(f"compiled the CPU kernel in {seconds:.1f} s; numba keeps it in {where}")


def _cmd_detect(args):
    params = params_from_args(args)
    if args.max_corners is not None and args.max_corners < 1:
        raise UsageError(f"argument --max-corners: expected a positive integer, not "
                         f"{args.max_corners}")
    jobs = args.jobs if args.jobs is not None else default_jobs()
    if args.backend == "cpu" and args.scheduler is None:
        _warm_up_cpu(_Feedback(args.quiet, True))
    task = functools.partial(_detect_task, params=params, backend=args.backend,
                             max_corners=args.max_corners, from_16_bit=args.from_16_bit,
                             formats=output_formats(args))

    def summary(outcome):
        corners = outcome.corners
        yield (f"{outcome.name}: {corners.width} x {corners.height}, {params.describe()}: "
               f"{len(corners)} corners in {outcome.info['seconds'] * 1e3:.1f} ms")

    return run_on_images(args, task, summary, jobs=jobs, scheduler=args.scheduler)


def _simulate_task(work, *, params, args, progress):
    from .detect import corner_maps
    from .sim import HardwareError, simulate
    item, paths = work
    vcd = paths.get("--vcd")
    try:
        image = load(item, args.from_16_bit, option="--from-16-bit")
    except ImageError as problem:
        return _Outcome(item.name, problem=str(problem))
    try:
        result = simulate(image.pixels, params.threshold, **params.options.to_dict(),
                          simulator=args.simulator, stalls=args.stalls, seed=args.seed,
                          max_width=args.max_width, lanes=args.lanes, vcd=vcd,
                          progress=progress)
    except ValueError as problem:
        return _Outcome(image.name, note=image.note,
                        problem=f"{image.name}: {_option_names(str(problem))}")
    except HardwareError as problem:
        return _Outcome(image.name, note=image.note,
                        failure=f"{image.name}: the processor broke the stream contract: "
                                f"{problem}")
    model = corner_maps(image.pixels, params.threshold, **params.options.to_dict())
    mismatches = int(np.count_nonzero((result.maps.corner != model.corner)
                                      | (result.maps.score != model.score)
                                      | (result.maps.candidate != model.candidate)))
    keypoints_match = result.corners == model.corners()
    outcome = _Outcome(image.name, result.corners, {
        "result": result, "mismatches": mismatches, "keypoints_match": keypoints_match},
        image.note)
    outcome.info["failed"] = bool(mismatches) or not keypoints_match  # the summary says how
    outcome.extra["simulation"] = {
        "simulator": result.simulator, "cycles": result.cycles, "lanes": result.lanes,
        "max_width": result.max_width, "stalls": args.stalls, "seed": args.seed,
        "mismatched_pixels": mismatches, "keypoints_match": keypoints_match,
        "matches": not mismatches and keypoints_match}
    return _texts(_with_overlay(outcome, image, paths.get("--overlay")), output_formats(args))


def _cmd_simulate(args):
    params = params_from_args(args)
    if args.max_width is not None:
        # The processor's own checks, before any image is read.
        processor_config(params.options, max_width=args.max_width, lanes=args.lanes)
    if args.vcd == "-":
        raise UsageError("--vcd needs a file: a waveform does not go to standard output")
    task = functools.partial(_simulate_task, params=params, args=args,
                             progress=lambda message: _say(message, to_stderr=True))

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

    return run_on_images(args, task, summary,
                         per_image_outputs={"--vcd": args.vcd} if args.vcd else None)


def _check_module_name(name):
    if not VERILOG_IDENTIFIER.fullmatch(name):
        raise UsageError(f"--name must be a Verilog identifier (a letter or _, then letters, "
                         f"digits, _ or $), not {name!r}")


def _cmd_verilog(args):
    from amaranth.back import verilog

    from .gateware import FastProcessor
    options = options_from_args(args)
    _check_module_name(args.name)
    config = processor_config(options, max_width=args.max_width, max_height=args.max_height,
                              lanes=args.lanes,
                              registered_rams=args.registered_rams or args.ecp5_block_rams,
                              ecp5_block_rams=args.ecp5_block_rams, keypoints=args.keypoints)
    check_outputs([], {"--output": [args.output]})
    text = verilog.convert(FastProcessor(config), name=args.name)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        write_text(args.output, text)
    where = "standard output" if args.output == "-" else args.output
    _say(f"wrote {where}: module {args.name}, max_width {args.max_width}, "
         f"{args.lanes} pixel(s) per clock, {options.describe()}", to_stderr=True)
    return 0


def _cmd_ip(args):
    from .ip import write_ip
    options = options_from_args(args)
    _check_module_name(args.name)
    config = processor_config(options, max_width=args.max_width, max_height=args.max_height,
                              lanes=args.lanes)
    folder = Path(args.output)
    if args.output == "-" or (folder.exists() and not folder.is_dir()):
        raise UsageError(f"--output {args.output} must be a folder: the IP is a set of files")
    problem = None if folder.is_dir() else _output_problem(folder)
    if problem:
        raise UsageError(f"--output {args.output} {problem}")
    paths = write_ip(config, args.output, name=args.name)
    _say(f"wrote {len(paths)} files to {args.output}: module {args.name}, max_width "
         f"{args.max_width}, max_height {args.max_height}, {args.lanes} pixel(s) per clock, "
         f"{options.describe()}", to_stderr=True)
    return 0


def _seed_list(text):
    try:
        seeds = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers such as 1,2,3, "
                                         f"not {text!r}") from None
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds, not {text!r}")
    return seeds


def _target_list(text):
    """target,target,... or 'none' (a report of its lane runs only)."""
    from .synth import TARGETS
    if text == "none":
        return ()
    names = tuple(text.split(","))
    for name in names:
        if name not in TARGETS:
            raise argparse.ArgumentTypeError(f"unknown target {name!r} (choose from "
                                             f"{', '.join(TARGETS)})")
    return names


def _lane_runs(text):
    """target:lanes:max_width[:top[:preset[:router]]],... (or 'none'): the syntax here, the
    values in _cmd_report."""
    from .synth import ROUTERS, TARGETS, TOPS
    from .synth.report import PRESETS, LaneRun
    if text == "none":
        return ()
    runs = []
    for part in text.split(","):
        fields = part.split(":")
        try:
            target, lanes, width, *rest = fields
            lanes, width = int(lanes), int(width)
            if len(rest) > 3:
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected target:lanes:max_width[:top[:preset[:router]]] such as "
                f"ecp5-85k:8:1024, ice40-hx8k:1:512:ip or "
                f"ecp5-85k:8:1024:processor:opencv:router2, not {part!r}") from None
        top, preset, router = (*rest, *("processor", spec.DEFAULT_PRESET, "")[len(rest):])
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
        runs.append(LaneRun(preset, target, lanes, width, top, router or None))
    return tuple(runs)


def _cmd_synth(args):
    from .synth import TARGETS, format_result, synthesize
    options = options_from_args(args)
    if args.speed is not None and TARGETS[args.target].nextpnr != "ecp5":
        raise UsageError(f"--speed applies to the ECP5 targets only, not {args.target}")
    if args.top == "ip" and not args.keypoints:
        raise UsageError("--top ip always has the keypoint stream: drop --no-keypoints")
    if args.freq is not None and not TARGETS[args.target].placed:
        raise UsageError(f"--freq applies to the placed targets only (iCE40, ECP5), not "
                         f"{args.target}")
    max_height = args.max_width if args.max_height is None else args.max_height
    processor_config(options, max_width=args.max_width, max_height=max_height,
                     lanes=args.lanes)
    check_outputs([], {"--json": [args.json] if args.json else []})
    result = synthesize(args.target, max_width=args.max_width, max_height=max_height,
                        **options.to_dict(), lanes=args.lanes,
                        registered_rams=args.registered_rams, keypoints=args.keypoints,
                        seeds=args.seeds, speed=args.speed, goal_mhz=args.freq,
                        work_dir=args.work_dir, top=args.top,
                        progress=lambda message: _say(message, to_stderr=True))
    for line in format_result(result):
        _say(line, to_stderr=args.json == "-")
    if args.json == "-":
        print(json_text(result.to_dict()), end="")
    elif args.json is not None:
        write_json(args.json, result.to_dict())
    return 0


def _cmd_report(args):
    from .synth import SynthResult
    from .synth.report import (
        report_files,
        run_report,
        timed_out_note,
        unfinished_text,
        write_report,
    )
    processor_config(spec.resolve_options(spec.DEFAULT_PRESET), max_width=args.max_width,
                     max_height=args.max_width)
    for run in args.lane_runs:
        processor_config(spec.resolve_options(run.preset), max_width=run.max_width,
                         max_height=run.max_width, lanes=run.lanes,
                         argument=f"--lane-runs: {run.argument}")
    if args.output == "-":
        raise UsageError("--output needs a file: the report is a Markdown file with its JSON "
                         "and its plot beside it, not one stream")
    check_outputs([], {"--output": report_files(args.output)})
    runs = ",".join(run.argument for run in args.lane_runs)
    # --jobs and --scheduler say where the runs go, not what they give: not in the command.
    command = (f"cornerpipe report --seeds {','.join(map(str, args.seeds))} --targets "
               f"{','.join(args.targets) or 'none'} --max-width {args.max_width} --lane-runs "
               f"{runs or 'none'} --timeout {args.timeout:g} --output {args.output}")
    say = lambda message: _say(message, to_stderr=True)  # noqa: E731
    outcomes, lane_outcomes = run_report(args.targets, args.seeds, args.max_width,
                                         args.lane_runs, timeout=args.timeout,
                                         jobs=args.jobs, scheduler=args.scheduler,
                                         progress=say)
    _, document, plot = write_report(args.output, outcomes, command=command, seeds=args.seeds,
                                     timeout=args.timeout, lane_outcomes=lane_outcomes)
    for (preset, target), result in outcomes.items():
        if not isinstance(result, SynthResult):
            _say(f"{preset} on {target}: {unfinished_text(result)}")
            continue
        fmax = "" if result.median_fmax_mhz is None else \
            f", {result.median_fmax_mhz:.1f} MHz, {result.frames_per_second:.0f} frames/s"
        _say(f"{preset} on {target}: {result.resources.luts} LUTs, "
             f"{result.resources.flip_flops} flip-flops, {result.resources.block_rams} block "
             f"RAMs{fmax}{_note(timed_out_note(result))}")
    _say(f"wrote {args.output}, {document} and {plot}", to_stderr=True)
    for run, result in lane_outcomes.items():
        outcome = (unfinished_text(result) if not isinstance(result, SynthResult) else
                   f"{result.resources.luts} LUTs, {result.median_fmax_mhz:.1f} MHz, "
                   f"{result.mpixels_per_second:.0f} Mpixel/s{_note(timed_out_note(result))}")
        what = "the IP core" if run.top == "ip" else run.preset
        _say(f"{what} on {run.target}, {run.lanes} pixels per clock, max_width "
             f"{run.max_width}: {outcome}")
    # A lane count that does not fit its device is an answer of the report, not a failure;
    # a base row without results (failed, or timed out on every seed) is.
    return 1 if any(not isinstance(result, SynthResult) for result in outcomes.values()) \
        else 0


def _note(text):
    return f" ({text})" if text else ""


def _add_detection_options(parser, threshold=True):
    group = parser.add_argument_group("detection")
    if threshold:
        group.add_argument("--threshold", "-t", type=int, default=spec.DEFAULT_THRESHOLD,
                           metavar="T",
                           help=f"intensity threshold 0..255 (default {spec.DEFAULT_THRESHOLD})")
    group.add_argument("--preset", default=spec.DEFAULT_PRESET, metavar="P",
                       help=f"{' or '.join(spec.PRESETS)} (default {spec.DEFAULT_PRESET}); "
                            "the options below override it")
    group.add_argument("--arc-length", type=int, metavar="N", help="contiguous pixels, 9..16")
    group.add_argument("--score", metavar="S", help=" or ".join(spec.SCORES))
    group.add_argument("--nms", type=int, metavar="K", help="NMS window: 0 (off), 3 or 5")
    group.add_argument("--nms-ties", metavar="T", help=" or ".join(spec.NMS_TIES))


def _frames(text):
    try:
        return parse_frames(text)
    except ValueError as problem:
        raise argparse.ArgumentTypeError(str(problem)) from None


def _add_image_options(parser):
    parser.add_argument("images", nargs="*", metavar="IMAGE",
                        help="picture or video files, folders, glob patterns (quoted: "
                             "cornerpipe expands them, ** spans folders) or - for a picture "
                             "on standard input (default: scikit-image's 512 x 512 camera)")
    group = parser.add_argument_group("input")
    group.add_argument("--recursive", "-r", action="store_true",
                       help="take the pictures and videos of the folders' subfolders too")
    group.add_argument("--frames", type=_frames, metavar="START:STOP:STEP",
                       help="the frames to take of videos, animated pictures and multi-page "
                            "TIFFs, counted from 0 like a Python slice (default: all)")
    group.add_argument("--from-16-bit", choices=FROM_16_BIT, metavar="HOW",
                       help="how to make 16-bit pictures 8-bit: high-byte (v >> 8) or scale "
                            "(the picture's own min..max to 0..255); without it they are "
                            "refused")
    group = parser.add_argument_group("output")
    group.add_argument("--json", metavar="FILE",
                       help='write corners as one JSON document, {"schema": 1, "images": '
                            "[...]} ('-' for stdout)")
    group.add_argument("--jsonl", metavar="FILE",
                       help="write corners as JSON Lines, one image per line ('-' for stdout)")
    group.add_argument("--csv", metavar="FILE",
                       help="write corners as CSV (image,x,y,score; '-' for stdout)")
    group.add_argument("--overlay", metavar="FILE.png",
                       help="write the image with its corners marked (one file per image)")
    group.add_argument("--quiet", "-q", action="store_true",
                       help="say nothing but errors: no summaries, notes or progress bar")


def _add_lanes_option(parser):
    from .gateware.layouts import LANES
    parser.add_argument("--lanes", type=int, choices=LANES, default=1, metavar="N",
                        help=f"pixels per clock: {', '.join(map(str, LANES))} (default 1)")


def _add_keypoints_option(parser):
    parser.add_argument("--keypoints", action=argparse.BooleanOptionalAction, default=True,
                        help="the keypoint-list output stream (default: on; --no-keypoints "
                             "gives the paper's interface, the dense stream only)")


def build_parser():
    parser = _Parser(prog="cornerpipe",
                     description="FAST corner detection: golden model, CPU path and FPGA "
                                 "processor (Kraft, Schmidt, Kasinski 2008).")
    from importlib import metadata
    parser.add_argument("--version", action="version",
                        version=f"cornerpipe {metadata.version('cornerpipe')}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                     parser_class=_Parser)
    parser.commands = {}
    commands.parent = parser
    for add_command in (_add_detect, _add_simulate, _add_verilog, _add_ip, _add_synth,
                        _add_report, _add_board):
        add_command(commands)
    return parser


def _command(commands, name, run, help):
    """The subcommand ``name``, which ``run(args)`` carries out."""
    parser = commands.add_parser(name, help=help)
    commands.parent.commands[name] = parser
    parser.set_defaults(run=run)
    return parser


def _add_seeds_option(parser):
    parser.add_argument("--seeds", type=_seed_list, default=(1, 2, 3), metavar="S,S,...",
                        help="nextpnr placement seeds; Fmax is their median (default 1,2,3)")


def _add_detect(commands):
    detect = _command(commands, "detect", _cmd_detect, "detect corners in images on the CPU")
    _add_image_options(detect)
    _add_detection_options(detect)
    from .detect import BACKENDS, DEFAULT_BACKEND
    detect.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                        help="cpu (numba, the default) or reference (the numpy golden model); "
                             "both give the same corners")
    detect.add_argument("--max-corners", type=_positive_int, metavar="N",
                        help="keep the N corners of highest score per image (of equal "
                             "scores, the first in raster order)")
    group = detect.add_argument_group("throughput")
    group.add_argument("--jobs", "-j", type=_positive_int, metavar="N",
                       help=f"images detected at once (default: every CPU, here "
                            f"{default_jobs()})")
    group.add_argument("--scheduler", metavar="ADDRESS",
                       help="run the batch on the Dask distributed cluster of this scheduler "
                            "(e.g. tcp://host:8786); its workers must see the files")


def _add_simulate(commands):
    from .sim import SIMULATORS
    simulate = _command(commands, "simulate", _cmd_simulate,
                        "stream images through the FPGA processor in a simulator and check it "
                        "against the golden model")
    _add_image_options(simulate)
    _add_detection_options(simulate)
    group = simulate.add_argument_group("simulation")
    group.add_argument("--simulator", choices=SIMULATORS, default=SIMULATORS[0],
                       help=f"default {SIMULATORS[0]}")
    group.add_argument("--stalls", type=_probability, default=0.0, metavar="P",
                       help="chance per cycle of an input gap and of an output stall")
    group.add_argument("--seed", type=int, default=0, help="seed for the stalls")
    group.add_argument("--max-width", type=_positive_int, metavar="W",
                       help="generate the processor for this width (default: fits the image)")
    _add_lanes_option(group)
    group.add_argument("--clock-mhz", type=_positive_float, default=130.0, metavar="F",
                       help="clock for the frames/s figure (default 130, the paper's)")
    group.add_argument("--vcd", metavar="FILE.vcd",
                       help="write a waveform of the simulation (one file per image)")


def _add_verilog(commands):
    from .gateware import TOP_NAME
    verilog = _command(commands, "verilog", _cmd_verilog, "write the processor as Verilog")
    _add_detection_options(verilog, threshold=False)
    _add_size_options(verilog)
    verilog.add_argument("--registered-rams", action="store_true",
                         help="a register behind the window's block RAM reads too (the "
                              "NMS's always have one), for ECP5")
    verilog.add_argument("--ecp5-block-rams", action="store_true",
                         help="the line buffers in ECP5 DP16KD blocks, instantiated with their "
                              "output register (implies --registered-rams)")
    _add_keypoints_option(verilog)
    _add_name_option(verilog, TOP_NAME)
    verilog.add_argument("-o", "--output", required=True, metavar="FILE.v",
                         help="where to write it ('-' for stdout)")


def _add_size_options(parser):
    """The options of the generated sizes: the widest and tallest frame, and the lanes."""
    parser.add_argument("--max-width", type=_positive_int, default=512, metavar="W",
                        help="line buffer depth, the widest frame (default 512)")
    parser.add_argument("--max-height", type=_positive_int, default=4096, metavar="H",
                        help="the tallest frame (default 4096)")
    _add_lanes_option(parser)


def _add_name_option(parser, default):
    parser.add_argument("--name", default=default,
                        help=f"Verilog module name (default {default})")


def _add_ip(commands):
    from .gateware.axi import IP_NAME
    ip = _command(commands, "ip", _cmd_ip,
                  "write the processor as an IP core: AXI4-Stream and AXI4-Lite Verilog, a "
                  "FuseSoC core, the register map as C, Python and Markdown")
    _add_detection_options(ip, threshold=False)
    _add_size_options(ip)
    _add_name_option(ip, IP_NAME)
    ip.add_argument("-o", "--output", required=True, metavar="DIR",
                    help="the folder to write the files into")


def _add_synth(commands):
    from .synth import ECP5_SPEEDS, TARGETS, TOPS
    synth = _command(commands, "synth", _cmd_synth,
                     "synthesise (and place and route) the processor for an FPGA and report "
                     "its resources, Fmax and frame rate")
    synth.add_argument("--target", required=True, choices=TARGETS, metavar="T",
                       help=f"one of {', '.join(TARGETS)}")
    synth.add_argument("--top", choices=TOPS, default=TOPS[0],
                       help="the bare processor (the default) or the IP core around it "
                            "(AXI4-Stream, AXI4-Lite registers, irq)")
    synth.add_argument("--max-width", type=_positive_int, default=512, metavar="W",
                       help="line buffer depth, and the simulated frame's width (default 512)")
    synth.add_argument("--max-height", type=_positive_int, metavar="H",
                       help="the tallest frame, and the simulated frame's height "
                            "(default: the width)")
    _add_detection_options(synth, threshold=False)
    _add_lanes_option(synth)
    _add_keypoints_option(synth)
    synth.add_argument("--registered-rams", action=argparse.BooleanOptionalAction,
                       help="a register behind the window's block RAM reads too, the NMS's "
                            "always have one (default: on for the ECP5 targets, where it is "
                            "the DP16KD blocks' output register; off for the others)")
    group = synth.add_argument_group("tools")
    _add_seeds_option(group)
    group.add_argument("--speed", type=int, choices=ECP5_SPEEDS, metavar="G",
                       help=f"ECP5 speed grade, {', '.join(map(str, ECP5_SPEEDS))} (default "
                            f"{max(ECP5_SPEEDS)}, the fastest)")
    group.add_argument("--freq", type=_positive_float, metavar="MHZ",
                       help="nextpnr's frequency goal (default: per target)")
    group.add_argument("--work-dir", metavar="DIR",
                       help="run the tools here (default: under the cornerpipe cache)")
    synth.add_argument("--json", metavar="FILE", help="write the results as JSON ('-' for "
                                                      "stdout)")


def _add_report(commands):
    from .synth import TARGETS
    from .synth.report import DEFAULT_TIMEOUT_SECONDS, LANE_RUNS
    report = _command(commands, "report", _cmd_report,
                      "synthesise both presets for every target and write docs/results.md, "
                      "docs/results.json and the plot docs/results.png")
    _add_seeds_option(report)
    report.add_argument("--targets", type=_target_list, default=tuple(TARGETS),
                        metavar="T,T,...",
                        help="the targets of the tables beside the paper's, or 'none' for "
                             f"the lane runs only (default {','.join(TARGETS)})")
    report.add_argument("--max-width", type=_positive_int, default=512, metavar="W",
                        help="line buffer depth and frame size W x W (default 512)")
    report.add_argument("--lane-runs", type=_lane_runs,
                        default=LANE_RUNS, metavar="T:N:W[:TOP[:PRESET[:ROUTER]]],...",
                        help="the runs with the keypoint list, target:lanes:max_width of the "
                             "processor, with :ip the IP core around it, with a preset "
                             "after the top (processor or ip) opencv instead of kraft2008, "
                             "and after that nextpnr's router (router1, the default, or "
                             "router2); or 'none' (default "
                             + ",".join(run.argument for run in LANE_RUNS) + ")")
    report.add_argument("--output", default="docs/results.md", metavar="FILE.md",
                        help="the Markdown report; the JSON and the PNG plot go beside it "
                             "(default docs/results.md)")
    group = report.add_argument_group("runs")
    group.add_argument("--timeout", type=_positive_float, default=DEFAULT_TIMEOUT_SECONDS,
                       metavar="SECONDS",
                       help="kill a placement run (one design, one seed) after this long; "
                            "its row says it timed out, and a rerun tries it again "
                            f"(default {DEFAULT_TIMEOUT_SECONDS})")
    group.add_argument("--jobs", "-j", type=_positive_int, metavar="N",
                       help="placement runs at once (default: every CPU, here "
                            f"{default_jobs()}; nextpnr uses one each)")
    group.add_argument("--scheduler", metavar="ADDRESS",
                       help="run them on the Dask distributed cluster of this scheduler "
                            "(e.g. tcp://host:8786); its workers must see the cornerpipe "
                            "cache, where finished runs are kept")


def _listen_address(text):
    host, colon, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not colon or not host or not 0 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT such as 127.0.0.1:5555, not "
                                         f"{text!r}")
    return host, number


def _add_board(commands):
    from .boards.tops import BOARDS
    board = _command(commands, "board", None,
                     "FPGA boards: build a bitstream, program it, run pictures through a board "
                     "over its UART, or simulate the whole board")
    actions = board.add_subparsers(dest="action", required=True, metavar="ACTION",
                                   parser_class=_Parser)
    parent = commands.parent

    def action(name, run, help):
        parser = actions.add_parser(name, help=help)
        parent.commands[f"board {name}"] = parser
        parser.set_defaults(run=run)
        return parser

    def board_option(parser):
        parser.add_argument("--board", required=True, choices=BOARDS, metavar="B",
                            help=f"one of {', '.join(BOARDS)}")

    def size_options(parser, what):
        parser.add_argument("--max-width", type=_positive_int, metavar="W",
                            help=f"the widest frame the design takes (default: {what})")
        parser.add_argument("--max-height", type=_positive_int, default=4096, metavar="H",
                            help="the tallest frame (default 4096)")
        parser.add_argument("--fifo-depth", type=_positive_int, metavar="N",
                            help="keypoint FIFO entries (default: the board's, "
                                 + ", ".join(f"{b.name} {b.fifo_depth}"
                                             for b in BOARDS.values()) + ")")

    build = action("build", _cmd_board_build, "build the board's bitstream and report its "
                                              "resources and timing at the board clock")
    board_option(build)
    size_options(build, ", ".join(f"{b.name} {b.max_width}" for b in BOARDS.values()))
    _add_detection_options(build, threshold=False)
    build.add_argument("-o", "--output", metavar="DIR",
                       help="the build folder (default: under the cornerpipe cache, "
                            "<cache>/boards/BOARD)")
    build.add_argument("--json", metavar="FILE", help="write the results as JSON ('-' for "
                                                      "stdout)")

    program = action("program", _cmd_board_program,
                     "load the built bitstream onto the board (or print the command)")
    board_option(program)
    program.add_argument("-o", "--output", metavar="DIR",
                         help="the build folder of `board build` (default: its default)")

    run = action("run", _cmd_board_run, "detect corners in images on a board (or a simulated "
                                        "one) over its UART")
    run.add_argument("--port", required=True, metavar="PORT",
                     help="a serial device (/dev/ttyUSB1) or any pyserial URL, such as "
                          "socket://127.0.0.1:5555 for `board simulate`")
    run.add_argument("--baud", type=_positive_int, default=3_000_000, metavar="B",
                     help="the serial device's baud rate (default 3000000, every board's)")
    run.add_argument("--timeout", type=_positive_float, default=10.0, metavar="S",
                     help="seconds without a byte before a reply counts as lost (default 10)")
    run.add_argument("--check", action="store_true",
                     help="compare every image's corners with the CPU detector's; exit 1 on "
                          "any difference")
    _add_image_options(run)
    _add_detection_options(run)

    simulate = action("simulate", _cmd_board_simulate,
                      "the whole board design in Verilator, its UART served on a TCP socket")
    board_option(simulate)
    simulate.add_argument("--listen", type=_listen_address, default=("127.0.0.1", 5555),
                          metavar="HOST:PORT",
                          help="where to serve the UART (default 127.0.0.1:5555; port 0 "
                               "picks a free one)")
    size_options(simulate, "64")
    _add_detection_options(simulate, threshold=False)


def _board_config(args, board, default_width):
    options = options_from_args(args)
    return processor_config(options, max_width=args.max_width or default_width,
                            max_height=args.max_height)


def _board_dir(args, board):
    from .tools import cache_dir
    return Path(args.output) if args.output else cache_dir() / "boards" / board.name


def _cmd_board_build(args):
    from .boards.build import build_bitstream
    from .boards.tops import board_spec
    board = board_spec(args.board)
    config = _board_config(args, board, board.max_width)
    folder = _board_dir(args, board)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--output {args.output} must be a folder")
    if args.json:
        check_outputs([], {"--json": [args.json]})
    result = build_bitstream(board, config, folder, fifo_depth=args.fifo_depth,
                             progress=lambda message: _say(message, to_stderr=True))
    resources = result.resources
    used = ", ".join(f"{name} {cell['used']}/{cell['available']}"
                     for name, cell in sorted(result.utilisation.items()) if cell["used"])
    counted = "" if resources is None else (
        f"{resources.luts} LUTs, {resources.flip_flops} flip-flops, {resources.block_rams} "
        f"block RAMs; ")
    _say(f"{board.description}: {result.bitstream} ({result.bitstream_bytes} bytes) in "
         f"{result.seconds:.0f} s; {counted}nextpnr: {used}")
    verdict = "met" if result.timing_met else "NOT MET"
    _say(f"timing {verdict}: Fmax {result.fmax_mhz:.1f} MHz against the {result.clock_mhz:g} "
         f"MHz board clock; max_width {config.max_width}, {config.options.describe()}, "
         f"keypoint FIFO {result.fifo_depth}, UART {board.baud} baud")
    if args.json:
        from dataclasses import asdict
        record = {**asdict(result), "timing_met": result.timing_met}
        if args.json == "-":
            sys.stdout.write(json_text(record))
        else:
            write_json(args.json, record)
    if not result.timing_met:
        error(f"timing is not met at the {board.name}'s {result.clock_mhz:g} MHz clock "
              f"(Fmax {result.fmax_mhz:.1f} MHz): do not use {result.bitstream}; try a "
              "smaller --max-width")
        return 1
    return 0


def _cmd_board_program(args):
    import shutil
    import subprocess

    from .boards.tops import board_spec
    board = board_spec(args.board)
    bitstream = _board_dir(args, board) / f"top.{board.bitstream}"
    if not bitstream.exists():
        raise UsageError(f"no bitstream at {bitstream}: run cornerpipe board build --board "
                         f"{board.name}" + (f" -o {args.output}" if args.output else "")
                         + " first")
    command = [part.format(bitstream=bitstream) for part in board.programmer]
    if shutil.which(command[0]) is None:
        _say(f"{command[0]} is not installed; to program the {board.description}, run:")
        _say(" ".join(command))
        return 0
    return subprocess.call(command)


def _board_task(work, *, board, info, params, check, formats, from_16_bit):
    from .boards.host import BoardError
    from .boards.protocol import ProtocolError
    item, paths = work
    try:
        image = load(item, from_16_bit, option="--from-16-bit")
    except ImageError as problem:
        return _Outcome(item.name, problem=str(problem))
    height, width = image.pixels.shape
    if width > info.max_width or height > info.max_height:
        return _Outcome(image.name, problem=f"{image.name}: {width} x {height} is larger than "
                                            f"the board's build takes ({info.max_width} x "
                                            f"{info.max_height})")
    start = time.perf_counter()
    try:
        corners, reply = board.detect(image.pixels, params)
    except (BoardError, ProtocolError) as problem:
        return _Outcome(image.name, note=image.note, failure=f"{image.name}: {problem}")
    seconds = time.perf_counter() - start
    outcome = _Outcome(image.name, corners, {"seconds": seconds, "reply": reply}, image.note)
    outcome.extra["board"] = {"found": reply.count, "dropped": reply.dropped,
                              "errors": reply.errors, "seconds": seconds}
    if reply.dropped:
        outcome.failure = (f"{image.name}: the board dropped {reply.dropped} of its "
                           f"{reply.count} keypoints (its FIFO of {info.fifo_depth} and the "
                           f"link could not carry them all)")
    if check:
        from .detect import detect
        expected = detect(image.pixels, params.threshold, **params.options.to_dict())
        matches = expected == corners
        outcome.extra["board"]["matches_cpu"] = bool(matches)
        outcome.info["matches"] = bool(matches)
        if not matches:
            outcome.info["failed"] = True
    return _texts(_with_overlay(outcome, image, paths.get("--overlay")), formats)


def _cmd_board_run(args):
    from .boards.host import Board, BoardError, open_port
    from .boards.protocol import ProtocolError
    params = params_from_args(args)
    try:
        port = open_port(args.port, None if args.port.startswith(("socket:", "loop:"))
                         else args.baud)
    except BoardError as problem:
        raise UsageError(f"--port {args.port}: {problem}") from None
    with port:
        board = Board(port, timeout=args.timeout)
        try:
            info = board.info()
        except (ProtocolError, BoardError) as problem:
            raise UsageError(f"--port {args.port}: no cornerpipe board answers there "
                             f"({problem})") from None
        asked, built = params.options.to_dict(), info.options.to_dict()
        asked.pop("preset")
        built.pop("preset")
        if asked != built:
            raise UsageError(f"the board's bitstream was built for {info.options.describe()}, "
                             f"not {params.options.describe()}: give the options it was built "
                             f"with, or build and program one for these")
        feedback = _Feedback(args.quiet, True)
        feedback.note(f"board at {args.port}: {info.describe()}")
        task = functools.partial(_board_task, board=board, info=info, params=params,
                                 check=args.check,
                                 formats=output_formats(args), from_16_bit=args.from_16_bit)

        def summary(outcome):
            corners, reply = outcome.corners, outcome.info["reply"]
            line = (f"{outcome.name}: {corners.width} x {corners.height}, {params.describe()}: "
                    f"{len(corners)} corners on the board in {outcome.info['seconds']:.2f} s")
            if reply.dropped:
                line += f" ({reply.dropped} of {reply.count} dropped)"
            if "matches" in outcome.info:
                line += ("; the same as the CPU detector" if outcome.info["matches"] else
                         "; DIFFERENT from the CPU detector")
            yield line

        return run_on_images(args, task, summary)


def _cmd_board_simulate(args):
    from .boards.simulate import start_simulation
    from .boards.tops import board_spec
    board = board_spec(args.board)
    config = _board_config(args, board, 64)
    host, port = args.listen
    process, address = start_simulation(board, config, host, port, fifo_depth=args.fifo_depth,
                                        progress=lambda message: _say(message, to_stderr=True))
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(143))
    try:
        _say(f"simulated {board.name} board (max_width {config.max_width}, "
             f"{config.options.describe()}, {board.clock_hz // board.baud} clock cycles per "
             f"bit) listening on {address}: cornerpipe board run --port socket://{address} "
             f"--preset {config.options.preset} ...")
        return process.wait()
    finally:
        signal.signal(signal.SIGTERM, previous)
        if process.poll() is None:
            process.kill()
            process.wait()


def main(argv=None):
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    _remember_typed(parser, argv)
    try:
        args = parser.parse_args(argv)
        return args.run(args)
    except (UsageError, ToolError) as problem:
        error(str(problem))
        return EXIT_USAGE
    except ValueError as problem:   # a library check this module did not make first
        error(_option_names(str(problem)))
        return EXIT_USAGE
    except BrokenPipeError:
        # The reader went away (`cornerpipe ... | head`): end quietly, and let Python's own
        # flush at exit find nothing to write.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except SchedulerUnreachable as problem:
        error(f"{_typed.get('scheduler', '--scheduler')} {problem.address!r}: {problem.reason}")
        return EXIT_USAGE
    except OSError as problem:  # an output file that cannot be written, and the like
        error(f"{getattr(problem, 'filename', None) or ''}: {problem.strerror or problem}"
              .lstrip(": "))
        return EXIT_USAGE
    except KeyboardInterrupt:
        error("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
