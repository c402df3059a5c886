"""What the commands over images share: the checks of their output files before any work,
what a run says (notes, summaries, the progress bar), and the run over every image through
the batch engine, with its exit status."""

import itertools
import os
import signal
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

from ..batch import connect, ordered_map
from ..files import CsvWriter, JsonLinesWriter, JsonListWriter, csv_text, json_line
from ..images import ImageError, write_overlay
from ..inputs import expand, load
from ..results import CSV_HEADER, JSON_SCHEMA
from . import ExitStatus
from .options import UsageError, option_name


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


def output_problem(path):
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
            problem = output_problem(path) or (
                _picture_extension_problem(path) if option in pictures else None)
            if problem:
                raise UsageError(f"{option} {path} {problem}")


def say(message, to_stderr=False):
    stream = sys.stderr if to_stderr else sys.stdout
    if Feedback.bar is not None:
        Feedback.bar.write(message, file=stream)
        stream.flush()
    else:
        print(message, file=stream, flush=True)


def progress(message):
    """A step of a long task, on stderr."""
    say(message, to_stderr=True)


def error(message):
    say(f"cornerpipe: error: {message}", to_stderr=True)


def _stderr_is_terminal():
    return sys.stderr.isatty()


class Feedback:
    """What a run says besides its results: notes and summaries (unless --quiet), and a
    progress bar on a terminal's stderr for more than one image."""
    bar = None   # the one progress bar of the process, while a batch runs

    def __init__(self, quiet, to_stderr):
        self.quiet, self.to_stderr = quiet, to_stderr

    def note(self, message):
        if not self.quiet:
            say(message, to_stderr=True)

    def summary(self, message):
        if not self.quiet:
            say(message, to_stderr=self.to_stderr)

    def start(self, total, unit="image"):
        if total > 1 and not self.quiet and _stderr_is_terminal():
            from tqdm import tqdm
            Feedback.bar = tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True,
                                 smoothing=0.1)

    def advance(self):
        if Feedback.bar is not None:
            Feedback.bar.update(1)

    def stop(self):
        if Feedback.bar is not None:
            Feedback.bar.close()
            Feedback.bar = None


@dataclass
class Outcome:
    """What the work on one image gives back to the loop that writes the results."""
    name: str
    corners: object = None
    info: dict = field(default_factory=dict)
    note: str = ""
    problem: str | None = None   # the image could not be used: one error line, exit 2
    failure: str | None = None   # the work went wrong: one error line, exit 1
    extra: dict = field(default_factory=dict)   # more of the image's JSON record
    texts: dict = field(default_factory=dict)   # "csv", "record": what the writers append


def read(item, from_16_bit):
    """(the image of ``item``, None), or (None, the :class:`Outcome` that says why it cannot
    be used)."""
    try:
        return load(item, from_16_bit), None
    except ImageError as problem:
        return None, Outcome(item.name, problem=problem.worded(option_name))


def with_texts(outcome, formats):
    """``outcome`` with the text of its CSV rows and JSON record, for those of ``formats``
    asked for: made by the task, so that the work of many corners runs in parallel."""
    corners = outcome.corners
    if corners is not None:
        if "csv" in formats:
            columns = [corners.x.tolist(), corners.y.tolist(), corners.score.tolist()]
            if corners.harris is not None:
                columns.append(corners.harris.tolist())
            outcome.texts["csv"] = csv_text(zip(itertools.repeat(outcome.name), *columns))
        if "record" in formats:
            outcome.texts["record"] = json_line({**corners.to_dict(outcome.name),
                                                 **outcome.extra})
    return outcome


def with_overlay(outcome, image, overlay):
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
                  scheduler=None, csv_header=CSV_HEADER):
    """Run ``task((item, paths))`` on every image the arguments name, through the batch
    engine, and write each result as it comes, in input order.

    ``task`` returns an :class:`Outcome` with the texts of :func:`output_formats`. ``paths``
    maps --overlay and the options in ``per_image_outputs`` (option -> template, such as
    --vcd) to the image's own file, all of them checked before any work. Returns the exit
    status: 130 when interrupted (with every image finished before written, and the files
    complete), else 2 when some image could not be used, else 1 when some task failed, else 0.
    ``csv_header`` is the --csv file's first row (its columns are the corners' rows).
    """
    stdout_busy = "-" in (args.json, args.csv, args.jsonl)
    feedback = Feedback(args.quiet, to_stderr=stdout_busy)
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
                              jobs=jobs, csv_header=csv_header)
    # The cluster is reached before any output is opened: an address that leads nowhere
    # must not cost the results an earlier run left in those files.
    with connect(scheduler) as client:
        return _run_and_write(args, task, summary_lines, sources, paths, total, feedback,
                              scheduler=client, csv_header=csv_header)


def _run_and_write(args, task, summary_lines, sources, paths, total, feedback, *, jobs=1,
                   scheduler=None, csv_header=CSV_HEADER):
    """:func:`run_on_images` once its outputs are checked: open them, run, write."""
    writers = []
    try:
        if args.csv:
            writers.append(("csv", CsvWriter(args.csv, csv_header)))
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
    status, done = ExitStatus.SUCCESS, 0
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
                status = ExitStatus.USAGE
            if outcome.failure is not None:
                error(outcome.failure)
            if outcome.failure is not None or outcome.info.get("failed"):
                status = max(status, ExitStatus.FAILURE)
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
        return ExitStatus.INTERRUPTED
    return status


