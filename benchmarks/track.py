#!/usr/bin/env python3
"""`cornerpipe track` per frame against OpenCV's ORB on the same frames: median milliseconds
per frame, inliers and, where the motion is known, the corner error of the homographies.

Run: .venv/bin/python benchmarks/track.py [--frames N] [--rounds N] [--video FILE]
     [--overlay FILE.png]

Frames: scikit-image's astronaut under a camera moving along a known path
(cornerpipe.tracking.synthetic.moving_camera, 640 x 480, noise sigma 3), and with --video the
first frames of a real video (Debian's opencv-doc vtest.avi, say). Contenders: cornerpipe's ORB
features on the CPU path and OpenCV's ORB at one level and at eight (1000 features each,
threshold 20, edge 31), each through the same tracker (BFMatcher with cross-check, RANSAC), so
that only the features differ; one thread each. Each round runs every contender over the frames
once, in a rotating order; times are medians over frames and rounds, the ratios those of the
medians; inliers, inlier ratio (inliers / matches) and corner error are medians over frames.
With --overlay, a frame from the middle of the synthetic path's overlay video (what `cornerpipe
track --video` draws) is saved as a PNG.
"""

import argparse
import statistics

import cv2
import numba
import numpy as np
import skimage.data
from PIL import Image

from cornerpipe.cli.options import positive_int
from cornerpipe.tracking import cpu_extractor, orb_reference, track
from cornerpipe.tracking.synthetic import corner_error, moving_camera

SIZE = (640, 480)


def video_frames(path, count):
    import av
    frames = []
    with av.open(path) as container:
        for frame in container.decode(video=0):
            frames.append(np.asarray(frame.to_image().convert("L")))
            if len(frames) == count:
                break
    return frames


def measure(frames, truths, rounds):
    contenders = {"cornerpipe": cpu_extractor(), "orb-1": orb_reference(1),
                  "orb-8": orb_reference(8)}
    list(track(frames[:2], extractor=contenders["cornerpipe"]))   # compile or load the kernels
    seconds = {name: [] for name in contenders}
    figures = {}
    for round_ in range(rounds):
        names = list(contenders)
        names = names[round_ % len(names):] + names[:round_ % len(names)]
        for name in names:
            records = list(track(frames, extractor=contenders[name]))
            seconds[name] += [sum(record["seconds"].values()) for record in records]
            if round_ == 0:
                later = records[1:]
                errors = [corner_error(record["homography"], truth, frames[0].shape[::-1])
                          for record, truth in zip(later, truths[1:])
                          if truth is not None and record["homography"] is not None]
                figures[name] = (
                    statistics.median(record["inliers"] for record in later),
                    statistics.median(record["inliers"] / max(record["matches"], 1)
                                      for record in later),
                    sum(record["keyframe_renewed"] for record in records),
                    statistics.median(errors) if errors else None)
    ours = statistics.median(seconds["cornerpipe"])
    print(f"{'':12} {'ms/frame':>9} {'ratio':>6} {'inliers':>8} {'inlier ratio':>13} "
          f"{'keyframes':>10} {'corner error px':>16}")
    for name in contenders:
        median = statistics.median(seconds[name])
        inliers, ratio, keyframes, error = figures[name]
        error = "-" if error is None else f"{error:.3f}"
        print(f"{name:12} {1e3 * median:9.2f} {median / ours:6.2f} {inliers:8.0f} "
              f"{ratio:13.3f} {keyframes:10d} {error:>16}")


def save_overlay(frames, picture):
    """Frame ``len(frames) // 2`` of the overlay video of ``frames`` into ``picture``."""
    import tempfile

    import av

    from cornerpipe.tracking.outputs import OverlayVideo
    with tempfile.TemporaryDirectory() as folder:
        video = OverlayVideo(f"{folder}/overlay.mp4")
        for frame, record in zip(frames, track(frames, with_features=True)):
            video.add(frame, record["_features"], record["_inlier_pairs"])
        video.close()
        with av.open(f"{folder}/overlay.mp4") as container:
            for index, frame in enumerate(container.decode(video=0)):
                if index == len(frames) // 2:
                    frame.to_image().save(picture)
                    break
    print(f"wrote {picture}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=positive_int, default=100)
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--video", help="a real video, whose first --frames frames are run too")
    parser.add_argument("--overlay", metavar="FILE.png",
                        help="save a frame of the synthetic path's overlay video here")
    args = parser.parse_args()
    numba.set_num_threads(1)
    cv2.setNumThreads(1)
    astronaut = np.asarray(Image.fromarray(skimage.data.astronaut()).convert("L"))
    path = list(moving_camera(astronaut, frames=args.frames, size=SIZE, noise=3.0, seed=2))
    print(f"synthetic path: {args.frames} frames of {SIZE[0]} x {SIZE[1]}, {args.rounds} "
          "rounds, one thread")
    measure([frame for frame, _ in path], [truth for _, truth in path], args.rounds)
    if args.overlay:
        save_overlay([frame for frame, _ in path], args.overlay)
    if args.video:
        frames = video_frames(args.video, args.frames)
        print(f"\n{args.video}: {len(frames)} frames of {frames[0].shape[1]} x "
              f"{frames[0].shape[0]}, {args.rounds} rounds, one thread")
        measure(frames, [None] * len(frames), args.rounds)


if __name__ == "__main__":
    main()
