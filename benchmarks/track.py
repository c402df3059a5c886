#!/usr/bin/env python3
"""`cornerpipe track` per 640 x 480 frame against OpenCV's ORB on the same frames: median
milliseconds per frame of each step, measured in one run.

Run: .venv/bin/python benchmarks/track.py [--frames N] [--rounds N]

Frames: scikit-image's astronaut under a camera moving along a known path
(cornerpipe.tracking.synthetic.moving_camera, noise sigma 3). Contenders: cornerpipe's ORB
features on the CPU path (one thread, as OpenCV's), and OpenCV's ORB at one level and at eight,
each through the same tracker (BFMatcher with cross-check, RANSAC), so that only the features
differ. Each round runs every contender over the frames once, in a rotating order; the
figures are medians over frames and rounds, the ratios those of the medians, and beside them
the median corner error of the estimated homographies against the true ones.
"""

import argparse
import statistics

import cv2
import numba
import numpy as np
import skimage.data

from cornerpipe.tracking import cpu_extractor, orb_reference, track
from cornerpipe.tracking.synthetic import corner_error, moving_camera

SIZE = (640, 480)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    numba.set_num_threads(1)
    cv2.setNumThreads(1)
    path = list(moving_camera(skimage.data.astronaut()[..., 1], frames=args.frames, size=SIZE,
                              noise=3.0))
    frames = [frame for frame, _ in path]
    contenders = {"cornerpipe": cpu_extractor(), "orb-1": orb_reference(1),
                  "orb-8": orb_reference(8)}
    list(track(frames[:2], extractor=contenders["cornerpipe"]))   # compile or load the kernels
    times = {name: {"features": [], "total": []} for name in contenders}
    errors = {name: [] for name in contenders}
    for round_ in range(args.rounds):
        names = list(contenders)
        names = names[round_ % len(names):] + names[:round_ % len(names)]
        for name in names:
            for record, (_, truth) in zip(track(frames, extractor=contenders[name]), path):
                times[name]["features"].append(record["seconds"]["features"])
                times[name]["total"].append(sum(record["seconds"].values()))
                if truth is not None and record["homography"] is not None and round_ == 0:
                    errors[name].append(corner_error(record["homography"], truth, SIZE))
    ours = statistics.median(times["cornerpipe"]["total"])
    print(f"{args.frames} frames of {SIZE[0]} x {SIZE[1]}, {args.rounds} rounds, one thread")
    print(f"{'':12} {'features ms':>12} {'frame ms':>10} {'ratio':>7} {'corner error px':>16}")
    for name in contenders:
        features = 1e3 * statistics.median(times[name]["features"])
        total = statistics.median(times[name]["total"])
        print(f"{name:12} {features:12.2f} {1e3 * total:10.2f} {total / ours:7.2f} "
              f"{np.median(errors[name]):16.3f}")


if __name__ == "__main__":
    main()
