"""What the commands over images share: the checks of their output files before any work,
what a run says (notes, summaries, the progress bar), and the run over every image through
the batch engine, with its exit status."""

import contextlib
import itertools
import os
import signal
import sys
import threading
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from PIL import Image

from ..batch import connect, ordered_map
from ..files import (
    CsvWriter,
    JsonLinesWriter,
    JsonListWriter,
    NpzWriter,
    Staging,
    csv_text,
    json_line,
    staged_for,
)
from ..images import ImageError, write_overlay
from ..inputs import expand, load
from ..results import CSV_HEADER, JSON_SCHEMA
from . import ExitStatus
from .options import UsageError, option_name

#: The exit statuses of a run over images, for its --help (README.md says the same).
EXIT_STATUSES = (
    "exit status: 0 when every image was done; 1 when some image failed (it could not be read, "
    "or not as 8-bit gray, or was too large; its overlay could not be written; its simulation "
    "differs from the golden model), the others done and recorded; 2 for a usage error (a bad "
    "option, an output refused, an argument that names no image: a missing file, an empty "
    "folder, a glob that matches nothing), in one line; 130 when interrupted by Ctrl-C, 143 by "
    "SIGTERM, with the images finished before in the files.")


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


def output_problem(path, new_folders=None):
    """Why ``path`` cannot be written (None if it can): checked before any work, so that a
    run does not end with results it cannot keep. ``new_folders``: how many missing folders
    above it the run makes (None: every one)."""
    if path.is_dir():
        return "is a directory"
    if path.exists():
        return None if os.access(path, os.W_OK) else "is not writable"
    folder, missing = path.parent, 0
    while not folder.exists():
        if missing == new_folders:
            return f"cannot be made: {folder} does not exist"
        folder, missing = folder.parent, missing + 1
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


def check_outputs(inputs, outputs, pictures=(), new_folders=None):
    """Refuse, before any work: two outputs to standard output, an output that is one of the
    ``inputs`` or another output, and one that cannot be written. ``outputs`` maps each
    option (as typed) to its paths; the options in ``pictures`` write pictures;
    ``new_folders`` maps an option to the missing folders above its files that the run makes
    (:func:`output_problem`; an option not in it: every one)."""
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
            problem = output_problem(path, (new_folders or {}).get(option)) or (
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
    problem: str | None = None   # the argument names no image: one error line, exit 2
    failure: str | None = None   # the image cannot be used or its work failed: exit 1
    extra: dict = field(default_factory=dict)   # more of the image's JSON record
    texts: dict = field(default_factory=dict)   # "csv", "record": what the writers append


def read(item, from_16_bit):
    """(the image of ``item``, None), or (None, the :class:`Outcome` that says why there is
    none: the argument names no image, or the image cannot be used)."""
    if item.problem is not None:
        return None, Outcome(item.name, problem=item.problem)
    try:
        return load(item, from_16_bit), None
    except ImageError as problem:
        return None, Outcome(item.name, failure=problem.worded(option_name))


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
        if "arrays" in formats:
            outcome.texts["arrays"] = (outcome.name, corners)
    return outcome


def with_overlay(outcome, image, overlay):
    """``outcome``, after writing its overlay (if asked for) or saying why that failed."""
    if overlay is not None:
        try:
            write_overlay(overlay, image.pixels, outcome.corners)
        except OSError as problem:
            outcome.failure = f"--overlay {staged_for(overlay)}: {problem.strerror or problem}"
    return outcome


class _Signals:
    """What the first Ctrl-C (SIGINT) or SIGTERM does while images are worked on: it sets
    ``stop``, which ends the batch at once; the second raises KeyboardInterrupt, which ends
    the process without finishing the files. Used as a context manager, which puts the
    previous handlers back."""
    NUMBERS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.stop, self.number = threading.Event(), None
        self._previous = {}

    def _handle(self, number, frame):
        if self.stop.is_set():
            raise KeyboardInterrupt
        self.number = number
        self.stop.set()

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._previous = {number: signal.signal(number, self._handle)
                              for number in self.NUMBERS}
        return self

    def __exit__(self, *exc_info):
        for number, handler in self._previous.items():
            signal.signal(number, handler)

    @property
    def status(self):
        return (ExitStatus.TERMINATED if self.number == signal.SIGTERM
                else ExitStatus.INTERRUPTED)


class _Files:
    """The files of a run over images. --csv, --jsonl and --json are written beside their
    files and moved into place at the end (:meth:`close`) if an image was recorded; the
    per-image files (``paths``: --overlay, --vcd) are written by the work into a staging
    folder beside them (:meth:`work_paths`), and moved into place one by one as the images'
    outcomes come (:meth:`finish`). A folder of per-image files is made if missing (its
    parent was checked), and removed again if it stays empty."""

    def __init__(self, args, paths, csv_header):
        self.writers, self._paths, self._made, self._staging = [], paths, [], {}
        try:
            if args.csv:
                self.writers.append(("csv", CsvWriter(args.csv, csv_header)))
            if args.jsonl:
                self.writers.append(("record", JsonLinesWriter(args.jsonl)))
            if args.json:
                self.writers.append(("record", JsonListWriter(
                    args.json, {"schema": JSON_SCHEMA}, "images")))
            if getattr(args, "npz", None):
                self.writers.append(("arrays", NpzWriter(args.npz)))
            for folder in dict.fromkeys(Path(path).parent for each in paths.values()
                                        for path in each):
                if not folder.exists():
                    folder.mkdir()
                    self._made.append(folder)
                self._staging[folder] = Staging(folder)
        except BaseException:
            self.close(keep=False)
            raise

    def _staged(self, option, index):
        target = Path(self._paths[option][index])
        return self._staging[target.parent], target

    def work_paths(self, index):
        """Where the work on image ``index`` writes its per-image files: option -> path."""
        return {option: staging.path(target) for option in self._paths
                for staging, target in [self._staged(option, index)]}

    def finish(self, outcome, index):
        """Write the records of ``outcome``, image ``index``, and put its files in place."""
        if outcome.corners is not None:
            for kind, writer in self.writers:
                writer.add(outcome.texts[kind])
        for option in self._paths:
            staging, target = self._staged(option, index)
            staging.place(target)

    def close(self, keep):
        """Put the files of records in place (``keep``) or drop them, and remove the staging
        folders; whatever interrupts it (a second Ctrl-C), what is left is dropped."""
        with contextlib.ExitStack() as cleanup:   # its callbacks run last first, each of them
            for folder in self._made:
                cleanup.callback(_remove_if_empty, folder)
            for staging in self._staging.values():
                cleanup.callback(staging.remove)
            for _, writer in self.writers:
                cleanup.callback(writer.close, False)   # a writer closed already: nothing
            for _, writer in self.writers:
                writer.close(keep)


def _remove_if_empty(folder):
    with contextlib.suppress(OSError):   # not empty: it holds files now
        folder.rmdir()


def output_formats(args):
    """The texts a task makes for the writers: "csv" for --csv, "record" for --json/--jsonl,
    "arrays" for --npz (a command that has it)."""
    return {kind for kind, asked in (("csv", args.csv), ("record", args.json or args.jsonl),
                                     ("arrays", getattr(args, "npz", None))) if asked}


def run_on_images(args, task, summary_lines, *, per_image_outputs=None, jobs=1,
                  scheduler=None, csv_header=CSV_HEADER):
    """Run ``task((item, paths))`` on every image the arguments name, through the batch
    engine, and write each result as it comes, in input order.

    ``task`` returns an :class:`Outcome` with the texts of :func:`output_formats`. ``paths``
    maps --overlay and the options in ``per_image_outputs`` (option -> template, such as
    --vcd) to where the task writes the image's own file, all of them checked before any
    work (see :class:`_Files`). Returns the exit status: 130 (143 for SIGTERM) when
    interrupted, with every image finished before written and the files complete; else 2
    when some argument named no image; else 1 when some image could not be used or its
    work failed; else 0. ``csv_header`` is the --csv file's first row (its columns are the
    corners' rows).
    """
    npz = getattr(args, "npz", None)
    stdout_busy = "-" in (args.json, args.csv, args.jsonl, npz)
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
               (("--json", args.json), ("--jsonl", args.jsonl), ("--csv", args.csv),
                ("--npz", npz))}
    outputs.update(paths)
    # The files of records go into folders that exist; a per-image file's folder is made.
    check_outputs([source.path for source in sources if source.path is not None], outputs,
                  pictures=("--overlay",),
                  new_folders={option: int(option in paths) for option in outputs})
    # Pillow warns (in two lines) of pictures between its limit and twice it, and reads them.
    warnings.simplefilter("ignore", Image.DecompressionBombWarning)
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
    given = {"items": 0, "all": False}

    def work(files):
        items = (item for source in sources for item in source.items())
        for index, item in enumerate(items):
            given["items"] += 1
            yield item, files.work_paths(index)
        given["all"] = True

    status, done, keep = ExitStatus.SUCCESS, 0, False
    with _Signals() as signals:
        files = _Files(args, paths, csv_header)
        feedback.start(total)
        try:
            for outcome in ordered_map(task, work(files), jobs=jobs, scheduler=scheduler,
                                       stop=signals.stop):
                files.finish(outcome, done)
                # A run that records no image leaves the files of records as they were.
                keep = keep or outcome.corners is not None
                if outcome.note:
                    feedback.note(f"{outcome.name}: {outcome.note}")
                for message in (outcome.problem, outcome.failure):
                    if message is not None:
                        error(message)
                if outcome.problem is not None:
                    status = ExitStatus.USAGE
                elif outcome.failure is not None or outcome.info.get("failed"):
                    status = max(status, ExitStatus.FAILURE)
                if outcome.corners is not None:
                    for line in summary_lines(outcome):
                        feedback.summary(line)
                done += 1
                feedback.advance()
        except KeyboardInterrupt:   # a second signal: end now, the files as they were
            keep = False
            raise
        finally:
            feedback.stop()
            files.close(keep)
    if not (given["all"] and done == given["items"]):
        error(f"interrupted after {done} of {total} images")
        return signals.status
    return status
