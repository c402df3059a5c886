"""``cornerpipe evaluate``: the repeatability, localisation and coverage benchmark of
cornerpipe's configurations beside OpenCV's detectors, into docs/quality.md, its JSON and its
plots."""

import argparse
import datetime
import shlex
import sys

from . import ExitStatus
from .options import (
    UsageError,
    add_command,
    add_jobs_option,
    add_scheduler_option,
    positive_float,
    positive_int,
)
from .runner import Feedback, check_outputs, progress

#: scikit-image's photographs the default report warps (shipped in its wheel).
DEFAULT_IMAGES = ("camera", "astronaut", "coffee", "chelsea")


def add_parser(subparsers):
    add_command(subparsers, "evaluate", run, "measure how repeatable the corners are on "
                "picture pairs with known homographies, beside OpenCV's detectors, and write "
                "docs/quality.md, docs/quality.json and its plots", _arguments,
                ("pictures", "evaluate", "plot"))


def _positive_list(convert):
    """A type for comma-separated distinct values of the type ``convert``, sorted."""
    def parse(text):
        values = tuple(convert(part) for part in text.split(","))
        if len(set(values)) < len(values):
            raise argparse.ArgumentTypeError(f"expected distinct values, not {text!r}")
        return tuple(sorted(values))
    return parse


def _arguments(parser):
    from ..quality.benchmark import (
        DEFAULT_COUNTS,
        DEFAULT_EPSILONS,
        DEFAULT_MARGIN,
        DEFAULT_THRESHOLD,
    )
    from ..quality.detectors import DEFAULT_CONFIGURATIONS, REFERENCES
    from ..quality.pairs import FAMILIES

    parser.add_argument("pairs", nargs="*", metavar="FOLDER",
                        help="folders of real pairs in the Oxford affine layout (img1.ppm ..., "
                             "H1to2p ...) or HPatches' (1.ppm ..., H_1_2 ...); Debian's "
                             "opencv-doc graf pair is added when installed")
    parser.add_argument("--images", nargs="+", metavar="IMAGE",
                        help="the pictures the synthetic warps are made of (default: "
                             f"scikit-image's {', '.join(DEFAULT_IMAGES)})")
    parser.add_argument("--no-opencv-doc", action="store_true",
                        help="leave out the graf pair of Debian's opencv-doc package")
    parser.add_argument("--families", default="all", metavar="F[:LEVEL:...],...",
                        help="the synthetic warps: " + ", ".join(FAMILIES) + ", each with its "
                             "levels after colons (light: gain/offset), or all (default) or "
                             "none")
    parser.add_argument("--configurations", default=",".join(DEFAULT_CONFIGURATIONS),
                        metavar="C,...",
                        help="cornerpipe's configurations: a preset, then +gauss3 or +gauss5 "
                             "(the prefilter) and +harris (ranked by the Harris response) "
                             "(default %(default)s)")
    parser.add_argument("--references", default=",".join(REFERENCES), metavar="R,...",
                        help="OpenCV's detectors beside them, or none (default %(default)s)")
    parser.add_argument("--counts", type=_positive_list(positive_int),
                        default=DEFAULT_COUNTS, metavar="N,...",
                        help="compare each detector's N strongest keypoints (default "
                             f"{','.join(map(str, DEFAULT_COUNTS))})")
    parser.add_argument("--epsilons", type=_positive_list(positive_float),
                        default=DEFAULT_EPSILONS, metavar="PX,...",
                        help="a keypoint is repeated within this distance (default "
                             f"{','.join(map(str, DEFAULT_EPSILONS))})")
    parser.add_argument("--threshold", "-t", type=int, default=DEFAULT_THRESHOLD, metavar="T",
                        help="the FAST threshold of cornerpipe's configurations and OpenCV's "
                             "FAST (default %(default)s: low, so that the count decides)")
    parser.add_argument("--margin", type=int, default=DEFAULT_MARGIN, metavar="PX",
                        help="leave out keypoints this close to either picture's edge "
                             "(default %(default)s)")
    parser.add_argument("--seed", type=int, default=1,
                        help="of the perspective jitter and the noise (default %(default)s)")
    parser.add_argument("--output", default="docs/quality.md", metavar="FILE.md",
                        help="the Markdown report; the JSON and the PNG plots go beside it "
                             "(default %(default)s)")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress")
    group = parser.add_argument_group("throughput")
    add_jobs_option(group, "pairs scored")
    add_scheduler_option(group, "the pairs", "the pictures")


def _names(text, make, parameter):
    if text == "none":
        return []
    names = [name for name in text.split(",") if name]
    if len(set(names)) < len(names):
        raise UsageError(f"--{parameter}: {text!r} names a detector twice")
    return [make(name) for name in names]


def _pictures(names):
    from ..extras import need
    from ..images import load_image
    if names is None:
        need("pictures")
        import skimage.data
        return {name: getattr(skimage.data, name)() for name in DEFAULT_IMAGES}
    return {name: load_image(name) for name in names}


def run(args):
    from ..files import write_text
    from ..quality import benchmark, pairs, report
    from ..quality.detectors import configuration, reference
    from ..spec import check_integer

    check_integer("threshold", args.threshold, least=0, most=255)
    check_integer("margin", args.margin, least=0)
    detectors = (_names(args.configurations, configuration, "configurations")
                 + _names(args.references, reference, "references"))
    if not detectors:
        raise UsageError("--configurations and --references: nothing to evaluate")
    families = pairs.parse_families(args.families)
    output = args.output
    json_path = output[:-3] + ".json" if output.endswith(".md") else output + ".json"
    check_outputs(args.images or [], {"--output": [output, json_path]})
    pictures = _pictures(args.images)
    real = [pair for folder in args.pairs for pair in pairs.folder_pairs(folder)]
    if not args.no_opencv_doc:
        real += list(pairs.opencv_doc_pairs())
    synthetic = list(pairs.synthetic_pairs(pictures, families, seed=args.seed))
    every = real + synthetic
    if not every:
        raise UsageError("no pairs: give --families, pictures or folders of pairs")
    feedback = Feedback(args.quiet, True)
    feedback.note(f"evaluate: {len(every)} pairs, {len(detectors)} detectors")
    feedback.start(len(every), unit="pair")
    rows = []
    try:
        for pair_rows in benchmark.score(every, detectors, counts=args.counts,
                                         epsilons=args.epsilons, threshold=args.threshold,
                                         margin=args.margin, jobs=args.jobs,
                                         scheduler=args.scheduler):
            rows += pair_rows
            feedback.advance()
    finally:
        feedback.stop()
    averaged = benchmark.average(rows)
    count, epsilon = report.headline(args.counts, args.epsilons)
    summary = report.summarise(averaged, detectors, count, epsilon)
    command = "cornerpipe " + " ".join(shlex.quote(word) for word in sys.argv[1:]) \
        if sys.argv[1:2] == ["evaluate"] else "cornerpipe evaluate"
    settings = {"threshold": args.threshold, "margin": args.margin, "seed": args.seed,
                "counts": list(args.counts), "epsilons": list(args.epsilons),
                "images": list(pictures), "real_pairs": [pair.level for pair in real],
                "families": {family: list(levels) for family, levels in families.items()},
                "detectors": [detector.name for detector in detectors]}
    plot_path = output[:-3] + ".png" if output.endswith(".md") else output + ".png"
    plots = report.plot(averaged, detectors, count, epsilon, plot_path)
    write_text(json_path, report.render_json(
        averaged, summary, command=command, settings=settings,
        date=datetime.date.today().isoformat()))
    write_text(output, report.render_markdown(averaged, summary, detectors, command=command,
                                              settings=settings, plots=plots))
    if summary.get("recommended"):
        progress(f"evaluate: recommended for trackers: {summary['recommended']}")
    written = [str(output), str(json_path), *(str(path) for _, path in plots)]
    progress(f"evaluate: wrote {', '.join(written[:-1])} and {written[-1]}")
    return ExitStatus.SUCCESS
