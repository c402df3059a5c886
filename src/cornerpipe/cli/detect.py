"""``cornerpipe detect``: corners of images on the CPU."""

import functools
import threading
import time

from ..batch import default_jobs
from ..results import CSV_HARRIS_HEADER, CSV_HEADER, RANKS
from . import runner
from .options import (
    UsageError,
    add_command,
    add_detection_options,
    add_grid_options,
    add_image_options,
    add_jobs_option,
    add_mask_option,
    add_scheduler_option,
    fill_detection_defaults,
    grid_from_args,
    mask_from_args,
    option_name,
    params_from_args,
    positive_int,
)


def add_parser(subparsers):
    parser = add_command(subparsers, "detect", run, "detect corners in images on the CPU",
                         _arguments)
    parser.epilog = runner.EXIT_STATUSES


def _arguments(parser):
    from ..detect import BACKENDS, DEFAULT_BACKEND
    from ..orb import DEFAULT_EDGE as ORB_EDGE
    add_image_options(parser)
    add_detection_options(parser, orb_defaults=True)
    add_mask_option(parser)
    parser.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                        help="cpu (numba, the default) or reference (the numpy golden model); "
                             "both give the same corners")
    parser.add_argument("--max-corners", type=positive_int, metavar="N",
                        help="keep the N corners ranked highest per image (by --rank), "
                             "written strongest first (of equal ones, the first in raster "
                             "order first); without it, every corner in raster order; with "
                             "--grid, of the grid's corners, every cell's best first, then "
                             "the strongest of the rest")
    parser.add_argument("--rank", choices=RANKS, default="score",
                        help="what --max-corners and --grid rank by: the score (the default) "
                             "or the Harris response of OpenCV's ORB (implies --harris)")
    parser.add_argument("--harris", action="store_true",
                        help="give each corner its Harris response, as OpenCV's ORB computes "
                             "it: a harris field in --json/--jsonl, a harris column in --csv")
    add_grid_options(parser)
    group = parser.add_argument_group("features")
    group.add_argument("--features", choices=("orb",),
                       help="orb: ORB features at one level, OpenCV's (angle, Harris response "
                            "and descriptor in the records), of the opencv preset's corners "
                            "(the default preset with it)")
    group.add_argument("--edge", type=int, default=ORB_EDGE, metavar="E",
                       help="with --features orb: keep the keypoints at least E pixels from "
                            "every edge, ORB's edgeThreshold (default %(default)s)")
    group.add_argument("--nfeatures", type=positive_int, metavar="N",
                       help="with --features orb: ORB's nfeatures, the 2N corners of highest "
                            "score, then the N of highest Harris response (default: all)")
    group.add_argument("--npz", metavar="FILE",
                       help="write every image's corners as arrays in one .npz: images, image "
                            "(each corner's index into images), x, y, score, and harris, angle "
                            "and descriptors when the corners have them ('-' for stdout)")
    group = parser.add_argument_group("throughput")
    add_jobs_option(group, "images detected")
    add_scheduler_option(group, "the batch", "the files")


def run(args):
    fill_detection_defaults(args, orb=args.features == "orb")
    params, mask = params_from_args(args), mask_from_args(args)
    grid = grid_from_args(args, params)
    if args.features == "orb":
        from ..detect import orb_params
        if grid is not None:
            raise UsageError("--grid does not go with --features orb (OpenCV's ORB at one level "
                             "has no grid)")
        params, _, _ = orb_params(params, args.edge, args.nfeatures)
    jobs = args.jobs if args.jobs is not None else default_jobs()
    if args.backend == "cpu" and args.scheduler is None:
        _warm_up_cpu(runner.Feedback(args.quiet, True))
        if args.features == "orb":
            from ..cpu import warm_up_features
            warm_up_features()   # keeps the ORB kernels' loading out of the first image's time
    # ORB features always carry ORB's Harris response.
    harris = args.harris or args.rank == "harris" or args.features == "orb"
    task = functools.partial(_task, params=params, backend=args.backend,
                             max_corners=args.max_corners, mask=mask, rank=args.rank,
                             harris=harris, grid=grid, features=args.features,
                             orb_options=dict(edge=args.edge, nfeatures=args.nfeatures),
                             from_16_bit=args.from_16_bit,
                             formats=runner.output_formats(args))

    described = params.describe() if grid is None else f"{params.describe()}, {grid.describe()}"

    def summary(outcome):
        corners = outcome.corners
        yield (f"{outcome.name}: {corners.width} x {corners.height}, {described}: "
               f"{len(corners)} corners in {outcome.info['seconds'] * 1e3:.1f} ms")

    return runner.run_on_images(args, task, summary, jobs=jobs, scheduler=args.scheduler,
                                csv_header=CSV_HARRIS_HEADER if harris else CSV_HEADER)


def _task(work, *, params, backend, max_corners, mask, rank, harris, grid, features,
          orb_options, from_16_bit, formats):
    """Load, detect and (for ``--overlay``) draw one image: what runs on a thread or a Dask
    worker. ``work`` is an (Item, {option: path}) pair."""
    from ..detect import detect
    from ..detect import features as orb_features
    from ..spec import ParameterError
    item, paths = work
    image, unusable = runner.read(item, from_16_bit)
    if unusable:
        return unusable
    start = time.perf_counter()
    try:
        if features == "orb":
            corners = orb_features(image.pixels, params, backend=backend, **orb_options)
            corners = corners if mask is None else corners.within(mask)
            corners = corners if max_corners is None else corners.strongest(max_corners, rank)
        else:
            corners = detect(image.pixels, params, backend=backend, max_corners=max_corners,
                             mask=mask, rank=rank, harris=harris, grid=grid)
    except ParameterError as error:   # a --mask of another size than this image's
        return runner.Outcome(image.name, note=image.note,
                              problem=f"{image.name}: {error.worded(option_name)}")
    seconds = time.perf_counter() - start
    outcome = runner.Outcome(image.name, corners, {"seconds": seconds}, image.note)
    return runner.with_texts(runner.with_overlay(outcome, image, paths.get("--overlay")),
                             formats)


def _warm_up_cpu(feedback):
    """Load the CPU kernel, or compile it (once per machine, some 30 s), saying so first when
    it is to be compiled (or, when numba's cache cannot tell, once it takes long enough to be
    noticed)."""
    from ..cpu import cache_state, compiled_before, warm_up
    announced = threading.Event()

    def announce():
        announced.set()
        feedback.note("compiling the CPU kernel (once per machine; about 30 s)...")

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
