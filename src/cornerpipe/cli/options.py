"""The command line's vocabulary: its parser, the argument types, every option more than one
subcommand takes (each defined here once), and the library's parameters in the words of the
command line (:func:`option_name`, :func:`spelled`)."""

import argparse

from .. import spec
from ..batch import default_jobs
from ..extras import need
from ..images import FROM_16_BIT, read_image
from ..inputs import parse_frames


class UsageError(Exception):
    """Reported as ``cornerpipe: error: <message>`` with exit status 2."""


class Parser(argparse.ArgumentParser):
    """A parser whose errors are :class:`UsageError`, and whose arguments a subcommand adds
    only when it is the one parsed (``arguments(parser)``, after checking the ``extras`` it
    needs): the modules its options name (Amaranth's, for the lanes and the targets) are
    imported only for the command that runs."""

    def __init__(self, *args, arguments=None, extras=(), **kwargs):
        super().__init__(*args, **kwargs)
        self._pending = arguments
        self._extras = extras

    def parse_known_args(self, args=None, namespace=None):
        if self._pending is not None:
            need(*self._extras)
            adding, self._pending = self._pending, None
            adding(self)
        return super().parse_known_args(args, namespace)

    def error(self, message):
        raise UsageError(message)


def add_command(subparsers, name, run, help, arguments, extras=()):
    """The subcommand ``name`` of ``subparsers``, which ``run(args)`` carries out, with the
    options ``arguments(parser)`` adds and the ``extras`` it needs to build them."""
    parser = subparsers.add_parser(name, help=help, arguments=arguments, extras=extras)
    parser.set_defaults(run=run, parser=parser)
    return parser


def add_subcommands(parser, dest, metavar):
    return parser.add_subparsers(dest=dest, required=True, metavar=metavar, parser_class=Parser)


# -- the library's parameters in the command line's words ------------------------------------

def option_name(parameter):
    """The long option that sets the library's ``parameter``: ``max_width`` is
    ``--max-width``."""
    return "--" + parameter.replace("_", "-")


def spelled(args, argv):
    """``parameter -> option`` for the messages of this command line: the option as ``argv``
    typed it ("-t", "--thr") when it gave it, else :func:`option_name` (always, when ``args``
    is None: a problem met before the command line was read)."""
    actions = {} if args is None else {action.dest: action for action in args.parser._actions}

    def name(parameter):
        action = actions.get(parameter)
        if action is not None:
            for token in reversed(argv[:argv.index("--")] if "--" in argv else argv):
                typed = token.split("=", 1)[0] if token.startswith("--") else token[:2]
                if typed in action.option_strings or (typed.startswith("--") and any(
                        option.startswith(typed) for option in action.option_strings)):
                    return typed
        return option_name(parameter)

    return name


# -- argument types --------------------------------------------------------------------------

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


def positive_int(text):
    return _number(text, int, lambda value: value >= 1, "a positive integer")


def positive_float(text):
    return _number(text, float, lambda value: value > 0.0, "a positive number")


def probability(text):
    return _number(text, float, lambda value: 0.0 <= value < 1.0, "a probability in [0, 1)")


def frames(text):
    try:
        return parse_frames(text)
    except ValueError as problem:
        raise argparse.ArgumentTypeError(str(problem)) from None


def seed_list(text):
    try:
        seeds = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers such as 1,2,3, "
                                         f"not {text!r}") from None
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds, not {text!r}")
    return seeds


# -- the options several subcommands share ---------------------------------------------------

def add_detection_options(parser, threshold=True, orb_defaults=False):
    """The detector's options. With ``orb_defaults`` (detect, which has --features orb) the
    threshold and the preset default to None, for :func:`fill_detection_defaults` to make
    ORB's (t = 20, the opencv preset) with --features orb and the others' otherwise."""
    from ..orb import DEFAULT_THRESHOLD as ORB_THRESHOLD
    from ..orb import PRESET as ORB_PRESET
    group = parser.add_argument_group("detection")
    with_orb = "; {} with --features orb, ORB's" if orb_defaults else ""
    if threshold:
        group.add_argument("--threshold", "-t", type=int,
                           default=None if orb_defaults else spec.DEFAULT_THRESHOLD,
                           metavar="T", help=f"intensity threshold 0..255 (default "
                                             f"{spec.DEFAULT_THRESHOLD}"
                                             f"{with_orb.format(ORB_THRESHOLD)})")
    group.add_argument("--preset", default=None if orb_defaults else spec.DEFAULT_PRESET,
                       metavar="P",
                       help=f"{' or '.join(spec.PRESETS)} (default {spec.DEFAULT_PRESET}"
                            f"{with_orb.format(ORB_PRESET)}); the options below override it")
    group.add_argument("--arc-length", type=int, metavar="N", help="contiguous pixels, 9..16")
    group.add_argument("--score", metavar="S", help=" or ".join(spec.SCORES))
    group.add_argument("--nms", type=int, metavar="K", help="NMS window: 0 (off), 3 or 5")
    group.add_argument("--nms-ties", metavar="T", help=" or ".join(spec.NMS_TIES))
    add_prefilter_option(group)


def add_prefilter_option(group, after=""):
    """``--prefilter``, the Gaussian before the segment test; ``after`` ends its help."""
    group.add_argument("--prefilter", metavar="F",
                       help=f"smooth the picture first: {' or '.join(spec.PREFILTERS)}, as "
                            f"OpenCV's GaussianBlur with k = 3 or 5 (default: none){after}")


def cell_size(text):
    """``--grid``'s WIDTHxHEIGHT; the library checks the sizes."""
    width, times, height = text.partition("x")
    if not (times and width.isdigit() and height.isdigit()):
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels such as 32x32, not "
                                         f"{text!r}")
    return int(width), int(height)


def add_grid_options(parser):
    """The grid that spreads the corners over the picture (docs/spec.md)."""
    group = parser.add_argument_group("grid")
    group.add_argument("--grid", type=cell_size, metavar="WxH",
                       help="keep the best corners of each cell of W x H pixels (default: no "
                            "grid)")
    group.add_argument("--per-cell", type=int, metavar="K",
                       help="the most corners a cell keeps (default 1 with --grid)")
    group.add_argument("--fallback-threshold", type=int, metavar="T",
                       help="below --threshold: where a cell has too few corners, take those "
                            "of a detection at T instead (ORB-SLAM's rule)")
    group.add_argument("--fallback-min", type=int, metavar="M",
                       help="too few is fewer than M (default 1 with --fallback-threshold)")


def add_mask_option(parser):
    parser.add_argument("--mask", metavar="FILE",
                        help="a picture of the images' size: corners only where it is not 0 "
                             "(after NMS, as OpenCV's mask); read as the images are")


def add_image_options(parser):
    """The images a command reads, and the results files and words it writes for them."""
    parser.add_argument("images", nargs="*", metavar="IMAGE",
                        help="picture or video files, folders, glob patterns (quoted: "
                             "cornerpipe expands them, ** spans folders) or - for a picture "
                             "on standard input (default: scikit-image's 512 x 512 camera)")
    group = parser.add_argument_group("input")
    group.add_argument("--recursive", "-r", action="store_true",
                       help="take the pictures and videos of the folders' subfolders too")
    group.add_argument("--frames", type=frames, metavar="START:STOP:STEP",
                       help="the frames to take of videos, animated pictures and multi-page "
                            "TIFFs, counted from 0 like a Python slice (default: all)")
    group.add_argument("--from-16-bit", choices=FROM_16_BIT, metavar="HOW",
                       help="how to make 16-bit pictures 8-bit: high-byte (v >> 8) or scale "
                            "(the picture's own min..max to 0..255); without it they are "
                            "refused")
    group = parser.add_argument_group("output")
    add_json_option(group, 'write corners as one JSON document, {"schema": 1, "images": '
                           "[...]}")
    group.add_argument("--jsonl", metavar="FILE",
                       help="write corners as JSON Lines, one image per line ('-' for stdout)")
    group.add_argument("--csv", metavar="FILE",
                       help="write corners as CSV (image,x,y,score, and harris with --harris; '-' "
                            "for stdout)")
    group.add_argument("--overlay", metavar="FILE.png",
                       help="write the image with its corners marked (one file per image)")
    group.add_argument("--quiet", "-q", action="store_true",
                       help="say nothing but errors: no summaries, notes or progress bar")


def add_json_option(parser, what="write the results as JSON"):
    parser.add_argument("--json", metavar="FILE", help=f"{what} ('-' for stdout)")


def _default(text):
    """How a help text ends: the default argparse fills in, or ``text`` that says what a
    default of None means."""
    return "(default %(default)s)" if text is None else f"(default: {text})"


def add_max_width_option(parser, what="line buffer depth, the widest frame", default=512,
                         default_text=None):
    """``--max-width``; a default of None says what it means in ``default_text``."""
    parser.add_argument("--max-width", type=positive_int, default=default, metavar="W",
                        help=f"{what} {_default(default_text)}")


def add_max_height_option(parser, what="the tallest frame", default=4096, default_text=None):
    parser.add_argument("--max-height", type=positive_int, default=default, metavar="H",
                        help=f"{what} {_default(default_text)}")


def add_grid_option(parser):
    """``--grid-max-per-cell``: the grid on the keypoint list, generated into the processor."""
    parser.add_argument("--grid-max-per-cell", type=int, default=0, metavar="M",
                        help="the grid on the keypoint list: at most M keypoints per cell, "
                             "cell size and per-cell count set at runtime (default 0, no grid)")


def add_lanes_option(parser):
    from ..gateware.layouts import LANES
    parser.add_argument("--lanes", type=int, choices=LANES, default=1, metavar="N",
                        help=f"pixels per clock: {', '.join(map(str, LANES))} "
                             "(default %(default)s)")


def add_keypoints_option(parser):
    parser.add_argument("--keypoints", action=argparse.BooleanOptionalAction, default=True,
                        help="the keypoint-list output stream (default: on; --no-keypoints "
                             "gives the paper's interface, the dense stream only)")


def add_name_option(parser, default):
    parser.add_argument("--name", default=default,
                        help="Verilog module name (default %(default)s)")


def add_seeds_option(parser):
    parser.add_argument("--seeds", type=seed_list, default=(1, 2, 3), metavar="S,S,...",
                        help="nextpnr placement seeds; Fmax is their median (default 1,2,3)")


def add_jobs_option(parser, what, why=""):
    parser.add_argument("--jobs", "-j", type=positive_int, metavar="N",
                        help=f"{what} at once "
                             f"{_default(f'every CPU, here {default_jobs()}{why}')}")


def add_scheduler_option(parser, what, sees):
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help=f"run {what} on the Dask distributed cluster of this scheduler "
                             f"(e.g. tcp://host:8786); its workers must see {sees}")


# -- the options as the library's objects ----------------------------------------------------

def options_from_args(args):
    """The :class:`~cornerpipe.spec.DetectorOptions` of --preset and its overrides."""
    return spec.resolve_options(args.preset, arc_length=args.arc_length, score=args.score,
                                nms=args.nms, nms_ties=args.nms_ties,
                                prefilter=args.prefilter)


def fill_detection_defaults(args, orb):
    """--threshold's and --preset's defaults where add_detection_options left them None: ORB's
    with ``orb`` (--features orb), else the detector's."""
    from ..orb import DEFAULT_THRESHOLD as ORB_THRESHOLD
    from ..orb import PRESET as ORB_PRESET
    if args.threshold is None:
        args.threshold = ORB_THRESHOLD if orb else spec.DEFAULT_THRESHOLD
    if args.preset is None:
        args.preset = ORB_PRESET if orb else spec.DEFAULT_PRESET


def params_from_args(args):
    """The :class:`~cornerpipe.spec.DetectorParams` of --threshold, --preset and its
    overrides."""
    return spec.resolve_params(args.threshold, options_from_args(args))


def grid_from_args(args, params):
    """The :class:`~cornerpipe.grid.GridParams` of --grid and its options, or None."""
    from ..grid import resolve_grid
    return resolve_grid(args.grid, threshold=params.threshold, per_cell=args.per_cell,
                        fallback_threshold=args.fallback_threshold,
                        fallback_min=args.fallback_min,
                        rank=getattr(args, "rank", None) if args.grid is not None else None)


def mask_from_args(args):
    """The --mask picture as a boolean array (None without --mask), read like the images
    (--from-16-bit included); a file that cannot be read is an ImageError that names it."""
    if args.mask is None:
        return None
    return read_image(args.mask, name=f"--mask {args.mask}",
                      from_16_bit=args.from_16_bit).pixels != 0


def processor_config(options, *, argument=None, **parameters):
    """The :class:`~cornerpipe.gateware.ProcessorConfig` of ``options`` and the sizes given;
    for sizes that came in the value of one ``argument`` ("--lane-runs ecp5-85k:8:1024"), a
    bad one is a UsageError in the library's words after that argument."""
    from ..gateware import ProcessorConfig
    try:
        return ProcessorConfig.create(options=options, **parameters)
    except spec.ParameterError as problem:
        if argument is None:
            raise
        raise UsageError(f"argument {argument}: {problem}") from None
