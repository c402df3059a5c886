"""ORB features on the CPU against OpenCV's ORB at one level: median milliseconds per frame,
one thread each, measured in one run.

Run: .venv/bin/python benchmarks/orb.py [--rounds N]

Frames: 640 x 480 and 1920 x 1080 mosaics of scikit-image's camera, astronaut (gray) and grass
(as benchmarks/cpu.py makes them), at t = 20 and edge 31, ORB's defaults. Ours is
``cornerpipe.features(image, t)`` as a user calls it (argument checks and the Corners result
included) on one thread, with ``nfeatures=500`` as OpenCV's default and with every keypoint.
OpenCV's is ``cv2.ORB_create(nlevels=1, fastThreshold=t).detectAndCompute(image, None)`` with
``cv2.setNumThreads(1)``: as created, it keeps its 500 best keypoints by Harris response (of
the 1000 best by FAST score) and describes those; ``OpenCV, all`` is the same with
``nfeatures`` large enough to keep every keypoint. Each round times every
contender once, in a rotating order, so that all see the same machine load; the figures are
medians over the rounds, the ratios those of the medians. Before timing, ours is checked to
find OpenCV's keypoints and give its descriptors.
"""

import argparse
import functools
import os
import platform

import cv2
import numpy as np

import cornerpipe
from cornerpipe import cpu
from cornerpipe.cli.options import positive_int
from cpu import gray, medians, mosaic, one_thread

IMAGES = ("camera", "astronaut", "grass")
SIZES = ((640, 480), (1920, 1080))
THRESHOLD = 20
EVERY = 1 << 20


def opencv(threshold, nfeatures=500):
    return cv2.ORB_create(nfeatures=nfeatures, nlevels=1, fastThreshold=threshold)


def check(image, threshold, nfeatures=EVERY):
    """Ours finds OpenCV's keypoints and gives its descriptors (for the bins' angles)."""
    ours = cornerpipe.features(image, threshold, nfeatures=nfeatures)
    detector = opencv(threshold, nfeatures)
    theirs = sorted((int(k.pt[1]), int(k.pt[0])) for k in detector.detect(image, None))
    if theirs != sorted(zip(ours.y.tolist(), ours.x.tolist())):
        raise SystemExit(f"{image.shape}: the keypoints differ from OpenCV's")
    _, descriptors = detector.compute(image, ours.to_cv_keypoints())
    if not np.array_equal(descriptors, ours.descriptors):
        raise SystemExit(f"{image.shape}: the descriptors differ from OpenCV's")
    return len(ours)


def contenders(image, threshold):
    return {
        "ours": one_thread(functools.partial(cornerpipe.features, image, threshold)),
        "ours 500": one_thread(functools.partial(cornerpipe.features, image, threshold,
                                                 nfeatures=500)),
        "cv2": functools.partial(opencv(threshold).detectAndCompute, image, None),
        "cv2 all": functools.partial(opencv(threshold, EVERY).detectAndCompute, image, None),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=positive_int, default=100,
                        help="rounds per 640 x 480 row (the 1080p row gets a quarter)")
    args = parser.parse_args()

    cv2.setNumThreads(1)
    cpu.warm_up()
    cpu.warm_up_features()
    print(f"OpenCV {cv2.__version__} on 1 thread (cv2.getNumThreads() {cv2.getNumThreads()}); "
          f"cornerpipe's CPU path on 1 thread; {platform.machine()}, {os.cpu_count()} CPUs")
    print()
    tiles = [gray(name) for name in IMAGES]
    print(f"{'size':>11} {'t':>3} | {'ours, 500':>9} {'OpenCV':>8} {'ratio':>5} | "
          f"{'ours, all':>9} {'OpenCV, all':>11} {'ratio':>5} | {'keypoints':>9}")
    for width, height in SIZES:
        image = mosaic(tiles, height, width)
        rounds = args.rounds if width * height <= 640 * 480 else max(args.rounds // 4, 10)
        keypoints = check(image, THRESHOLD)
        check(image, THRESHOLD, 500)
        ms = {key: value * 1e3 for key, value in
              medians(contenders(image, THRESHOLD), rounds).items()}
        print(f"{width:>5} x {height:<4} {THRESHOLD:>3} | {ms['ours 500']:9.2f} "
              f"{ms['cv2']:8.2f} {ms['ours 500'] / ms['cv2']:5.2f} | {ms['ours']:9.2f} "
              f"{ms['cv2 all']:11.2f} {ms['ours'] / ms['cv2 all']:5.2f} | {keypoints:9}")
    print()
    print("milliseconds: median per frame. ours, 500: cornerpipe.features(nfeatures=500); "
          "OpenCV: ORB_create(nlevels=1).detectAndCompute (nfeatures 500); ours, all and "
          "OpenCV, all: every keypoint described. ratio: ours / OpenCV's.")


if __name__ == "__main__":
    main()
