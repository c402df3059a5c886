"""``cornerpipe track``: ORB features followed through a video, a folder or a glob of frames,
from the CPU path or a board, with OpenCV's ORB beside them on request."""

import numpy as np

from . import ExitStatus
from .options import (
    UsageError,
    add_command,
    add_grid_options,
    add_prefilter_option,
    frames,
    positive_int,
)
from .runner import Feedback, check_outputs, progress


def add_parser(subparsers):
    add_command(subparsers, "track", run, "follow ORB features through a video or frames: "
                "matches, inliers and the homography per frame", _arguments,
                ("track",))


def _camera(text):
    import argparse
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or values[0] <= 0 or values[1] <= 0:
        raise argparse.ArgumentTypeError(f"expected fx,fy,cx,cy with fx, fy > 0, not {text!r}")
    return values


def _ratio(text):
    import argparse
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number between 0 and 1, not {text!r}")
    return value


def _arguments(parser):
    from ..tracking import DEFAULT_KEYFRAME_INLIERS, DEFAULT_MAX_FEATURES, MATCHERS
    parser.add_argument("inputs", nargs="*", metavar="INPUT",
                        help="a video, a folder of frames or a glob pattern (quoted), in order "
                             "(default: a camera moved over scikit-image's astronaut along a "
                             f"known path, {SYNTHETIC_FRAMES} frames of 640 x 480)")
    parser.add_argument("--frames", type=frames, metavar="START:STOP:STEP",
                        help="the frames to take of a video, counted from 0 like a Python slice")
    group = parser.add_argument_group("features")
    group.add_argument("--backend", choices=("cpu", "reference", "ip"), default="cpu",
                       help="cpu (numba, the default), reference (the golden model) or ip "
                            "(the IP core in Verilator, driven through its AXI4-Lite registers "
                            "and streams; the orientations and descriptors of its corners "
                            "are computed on the host)")
    group.add_argument("--port", metavar="PORT",
                       help="take each frame's corners from a board on this serial port (or "
                            "socket://HOST:PORT for `board simulate`); the orientations and "
                            "descriptors of its corners are computed on the host")
    group.add_argument("--threshold", "-t", type=int, default=20, metavar="T",
                       help="the FAST threshold (default %(default)s, ORB's)")
    add_prefilter_option(group, after="; the features are described on the picture as it "
                                      "is")
    group.add_argument("--edge", type=int, default=31, metavar="E",
                       help="no features within E pixels of the edge (default %(default)s, "
                            "ORB's edgeThreshold)")
    group.add_argument("--max-features", type=positive_int, default=DEFAULT_MAX_FEATURES,
                       metavar="N", help="the features of highest Harris response kept per "
                                         "frame (default %(default)s)")
    add_grid_options(parser)
    group = parser.add_argument_group("matching")
    group.add_argument("--matcher", choices=MATCHERS, default="cross-check",
                       help="cross-checked nearest descriptors (the default) or Lowe's ratio "
                            "test")
    group.add_argument("--ratio", type=_ratio, default=0.8,
                       help="Lowe's ratio with --matcher ratio (default %(default)s)")
    group.add_argument("--keyframe-inliers", type=positive_int,
                       default=DEFAULT_KEYFRAME_INLIERS, metavar="N",
                       help="renew the keyframe when fewer of its matches survive RANSAC "
                            "(default %(default)s)")
    group.add_argument("--camera", type=_camera, metavar="FX,FY,CX,CY",
                       help="the camera matrix: each record gets the relative pose "
                            "(essential matrix, recoverPose)")
    group = parser.add_argument_group("output")
    group.add_argument("--jsonl", default="-", metavar="FILE",
                       help="one JSON record per frame (default - for stdout)")
    group.add_argument("--video", metavar="FILE.mp4",
                       help="the frames with the tracks of the last frames drawn on them")
    group.add_argument("--plot", metavar="FILE.png", help="inliers and time per frame")
    group.add_argument("--reference", metavar="FILE",
                       help="run OpenCV's ORB (one level and eight) on the same frames and "
                            "write its records, with a 'detector' field, as JSON Lines here")
    group.add_argument("--quiet", "-q", action="store_true", help="no progress")


#: The frames of the built-in input.
SYNTHETIC_FRAMES = 100


def _synthetic(args):
    """The built-in input: the frames of tracking.synthetic.moving_camera."""
    from ..extras import need
    need("pictures")
    import skimage.data
    from PIL import Image

    from ..tracking.synthetic import moving_camera
    astronaut = np.asarray(Image.fromarray(skimage.data.astronaut()).convert("L"))
    indices = range(SYNTHETIC_FRAMES)[args.frames or slice(None)]
    if not indices:
        raise UsageError(f"--frames selects none of the built-in path's {SYNTHETIC_FRAMES} "
                         "frames")

    def read():
        for index, (frame, _) in enumerate(moving_camera(astronaut, frames=SYNTHETIC_FRAMES)):
            if index in indices:
                yield f"synthetic#{index}", frame
    return read, len(indices)


def _frames(args):
    from ..inputs import expand, load
    if not args.inputs:
        return _synthetic(args)
    sources = list(expand(args.inputs, frames=args.frames))
    for source in sources:
        if source.kind == "problem":
            raise UsageError(f"{source.name}: {source.problem}")
    if not sum(source.count for source in sources):
        raise UsageError("the inputs hold no frames")

    def read():
        for source in sources:
            for item in source.items():
                yield item.name, load(item).pixels
    return read, sum(source.count for source in sources)


def _extractor(args):
    from ..tracking import board_extractor, cpu_extractor, ip_extractor
    if args.port is not None:
        return board_extractor(args.port, threshold=args.threshold, edge=args.edge,
                               max_features=args.max_features)
    if args.backend == "ip":
        return ip_extractor(args.threshold, args.edge, args.max_features,
                            prefilter=args.prefilter, progress=progress)
    return cpu_extractor(args.threshold, args.edge, args.max_features, backend=args.backend,
                         grid=args.spread, prefilter=args.prefilter)


def run(args):
    from .. import spec
    from ..files import JsonLinesWriter, json_line
    from ..orb import check_edge
    from ..tracking import orb_reference, track
    from ..tracking.outputs import OverlayVideo, plot_records
    spec.check_integer("threshold", args.threshold, least=0, most=255)
    check_edge(args.edge)
    if args.port is not None and args.backend != "cpu":
        raise UsageError(f"--port takes the corners from the board: it does not go with "
                         f"--backend {args.backend}")
    from ..grid import resolve_grid
    # The grid ranks as ORB ranks, by the Harris response.
    args.spread = resolve_grid(args.grid, threshold=args.threshold, per_cell=args.per_cell,
                               fallback_threshold=args.fallback_threshold,
                               fallback_min=args.fallback_min,
                               rank="harris" if args.grid is not None else None)
    if args.prefilter is not None:
        spec.resolve_options(prefilter=args.prefilter)   # one line for an unknown one
        if args.port is not None:
            raise UsageError("--prefilter does not go with --port: the boards are built "
                             "without one")
    if args.spread is not None and (args.port is not None or args.backend == "ip"):
        raise UsageError("--grid spreads the CPU path's corners: it does not go with "
                         + ("--port" if args.port is not None else "--backend ip"))
    check_outputs(args.inputs, {option: [path] for option, path in (
        ("--jsonl", args.jsonl), ("--video", args.video), ("--plot", args.plot),
        ("--reference", args.reference)) if path is not None}, pictures=("--plot",))
    read, total = _frames(args)
    options = dict(matcher=args.matcher, ratio=args.ratio,
                   keyframe_inliers=args.keyframe_inliers, camera=args.camera)
    feedback = Feedback(args.quiet or args.jsonl == "-", True)
    feedback.start(total, unit="frame")
    runs, video = [[]], OverlayVideo(args.video) if args.video else None
    last = {}

    def remembered():   # the frame track() works on, for the video: one at a time
        for name, pixels in read():
            last["pixels"] = pixels
            yield name, pixels
    try:
        with JsonLinesWriter(args.jsonl) as records:
            for record in track(remembered(), extractor=_extractor(args), with_features=True,
                                **options):
                frame_features = record.pop("_features")
                pairs = record.pop("_inlier_pairs")
                if video is not None:
                    video.add(last["pixels"], frame_features, pairs)
                records.add(json_line(record))
                runs[0].append(record)
                feedback.advance()
        if args.reference:
            with JsonLinesWriter(args.reference) as references:
                for levels in (1, 8):
                    extract = orb_reference(levels, args.threshold, args.edge,
                                            args.max_features)
                    runs.append([])
                    for record in track(read(), extractor=extract, **options):
                        record = {"detector": f"orb-{levels}", **record}
                        references.add(json_line(record))
                        runs[-1].append(record)
    finally:
        feedback.stop()
        if video is not None:
            video.close()
    if args.plot:
        plot_records(runs, args.plot, labels=("cornerpipe", "orb-1", "orb-8")[:len(runs)])
    inliers = [record["inliers"] for record in runs[0][1:]]
    if not args.quiet:
        median = sorted(inliers)[len(inliers) // 2] if inliers else 0
        progress(f"track: {len(runs[0])} frames, median {median} inliers to the previous frame")
    return ExitStatus.SUCCESS

