"""``cornerpipe detect``: corners of images on the CPU."""

import functools
import threading
import time

from ..batch import default_jobs
from ..results import CSV_HARRIS_HEADER, CSV_HEADER, RANKS
from . import runner
from .options import (
    add_command,
    add_detection_options,
    add_grid_options,
    add_image_options,
    add_jobs_option,
    add_mask_option,
    add_scheduler_option,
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
    add_image_options(parser)
    add_detection_options(parser)
    add_mask_option(parser)
    parser.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                        help="cpu (numba, the default) or reference (the numpy golden model); "
                             "both give the same corners")
    parser.add_argument("--max-corners", type=positive_int, metavar="N",
                        help="keep the N corners ranked highest per image (by --rank), "
                             "written strongest first (of equal ones, the first in raster "
                             "order first); without it, every corner in raster order; with "
                             "--grid, of the grid's corners, every cell's best first")
    parser.add_argument("--rank", choices=RANKS, default="score",
                        help="what --max-corners and --grid rank by: the score (the default) "
                             "or the Harris response of OpenCV's ORB (implies --harris)")
    parser.add_argument("--harris", action="store_true",
                        help="give each corner its Harris response, as OpenCV's ORB computes "
                             "it: a harris field in --json/--jsonl, a harris column in --csv")
    add_grid_options(parser)
    group = parser.add_argument_group("throughput")
    add_jobs_option(group, "images detected")
    add_scheduler_option(group, "the batch", "the files")


def run(args):
    params, mask = params_from_args(args), mask_from_args(args)
    grid = grid_from_args(args, params)
    jobs = args.jobs if args.jobs is not None else default_jobs()
    if args.backend == "cpu" and args.scheduler is None:
        _warm_up_cpu(runner.Feedback(args.quiet, True))
    harris = args.harris or args.rank == "harris"
    task = functools.partial(_task, params=params, backend=args.backend,
                             max_corners=args.max_corners, mask=mask, rank=args.rank,
                             harris=harris, grid=grid, from_16_bit=args.from_16_bit,
                             formats=runner.output_formats(args))

    described = params.describe() if grid is None else f"{params.describe()}, {grid.describe()}"

    def summary(outcome):
        corners = outcome.corners
        yield (f"{outcome.name}: {corners.width} x {corners.height}, {described}: "
               f"{len(corners)} corners in {outcome.info['seconds'] * 1e3:.1f} ms")

    return runner.run_on_images(args, task, summary, jobs=jobs, scheduler=args.scheduler,
                                csv_header=CSV_HARRIS_HEADER if harris else CSV_HEADER)


def _task(work, *, params, backend, max_corners, mask, rank, harris, grid, from_16_bit,
          formats):
    """Load, detect and (for ``--overlay``) draw one image: what runs on a thread or a Dask
    worker. ``work`` is an (Item, {option: path}) pair."""
    from ..detect import detect
    from ..spec import ParameterError
    item, paths = work
    image, unusable = runner.read(item, from_16_bit)
    if unusable:
        return unusable
    start = time.perf_counter()
    try:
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
    """Load the CPU kernel, or compile it (once per machine, some 15 s), saying so first when
    it is to be compiled (or, when numba's cache cannot tell, once it takes long enough to be
    noticed)."""
    from ..cpu import cache_state, compiled_before, warm_up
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
