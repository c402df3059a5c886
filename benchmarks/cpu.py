"""The CPU backend against OpenCV's FAST: median milliseconds per frame, measured in one run.

Run: .venv/bin/python benchmarks/cpu.py [--rounds N]

Frames: scikit-image's camera, astronaut (gray) and grass (512 x 512), at t = 20 and 35, and
a 1920 x 1080 mosaic of the same three images (so its time per pixel can be compared with
theirs). Ours is ``cornerpipe.detect`` as a user calls it (argument checks and the Corners
result included), for both presets, with the driver's threads and on one thread; OpenCV is
``cv2.FastFeatureDetector_create(t, True, TYPE_9_16).detect``, the work of the ``opencv``
preset, which runs on one thread: the ratios are those of our one-thread figures. Each round
times every contender once, in a rotating order, so that all see the same machine load; the
figures are medians over the rounds, the ratios those of the medians.

It first reports how long the cpu backend's first call takes: in this process, and in two new
processes sharing an empty numba cache (the first compiles the kernels, the second loads them).
"""

import argparse
import functools
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import cv2
import numba
import numpy as np
import skimage.data
from PIL import Image

import cornerpipe
from cornerpipe import cpu
from cornerpipe.cli.options import positive_int
from cornerpipe.cpu import driver

IMAGES = ("camera", "astronaut", "grass")
THRESHOLDS = (20, 35)


def gray(name):
    if name == "astronaut":
        return np.asarray(Image.fromarray(skimage.data.astronaut()).convert("L"))
    return getattr(skimage.data, name)()


def mosaic(images, height=1080, width=1920):
    """The images side by side, row after row, cut to height x width."""
    tile = images[0].shape[0]
    columns = -(-width // tile)
    rows = -(-height // tile)
    cells = [images[k % len(images)] for k in range(rows * columns)]
    grid = np.vstack([np.hstack(cells[r * columns:(r + 1) * columns]) for r in range(rows)])
    return np.ascontiguousarray(grid[:height, :width])


def opencv_points(image, threshold):
    detector = cv2.FastFeatureDetector_create(threshold, True, cv2.FAST_FEATURE_DETECTOR_TYPE_9_16)
    return sorted((int(p.pt[1]), int(p.pt[0]), int(p.response)) for p in detector.detect(image))


def one_thread(function):
    def run():
        threads, driver.THREADS = driver.THREADS, 1  # where the driver reads it
        try:
            return function()
        finally:
            driver.THREADS = threads
    return run


def contenders(image, threshold):
    detector = cv2.FastFeatureDetector_create(threshold, True, cv2.FAST_FEATURE_DETECTOR_TYPE_9_16)
    kraft2008 = functools.partial(cornerpipe.detect, image, threshold, preset="kraft2008")
    opencv = functools.partial(cornerpipe.detect, image, threshold, preset="opencv")
    return {
        "kraft2008": kraft2008,
        "opencv": opencv,
        "kraft2008-1": one_thread(kraft2008),
        "opencv-1": one_thread(opencv),
        "cv2": functools.partial(detector.detect, image),
    }


def medians(functions, rounds):
    """Median seconds of each function over ``rounds`` rounds that call each once, the order
    rotating from round to round."""
    names = list(functions)
    times = {name: [] for name in names}
    for name in names:  # one call each before timing: caches, lazy initialisation
        functions[name]()
    for r in range(rounds):
        for name in names[r % len(names):] + names[:r % len(names)]:
            begin = time.perf_counter()
            functions[name]()
            times[name].append(time.perf_counter() - begin)
    return {name: statistics.median(values) for name, values in times.items()}


def first_calls():
    """Seconds of cpu.warm_up() in two fresh processes sharing an empty numba cache: the first
    compiles the kernels, the second loads them."""
    script = ("import json; from cornerpipe import cpu; "
              "print(json.dumps([cpu.warm_up(), cpu.cache_state()[1]]))")
    results = []
    with tempfile.TemporaryDirectory() as cache:
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", script], check=True, text=True,
                                 capture_output=True, env={**os.environ, "NUMBA_CACHE_DIR": cache})
            results.append(json.loads(out.stdout))
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=positive_int, default=300,
                        help="rounds per 512 x 512 row (the 1080p rows get a quarter)")
    args = parser.parse_args()

    first_call = cpu.warm_up()
    path, loaded = cpu.cache_state()
    how = f"loaded from numba's disk cache in {path}" if loaded else "compiled (now cached)"
    print(f"first call of the cpu backend in this process: {first_call:.2f} s, kernels {how}")
    (cold, cold_loaded), (warm, warm_loaded) = first_calls()
    assert not cold_loaded and warm_loaded
    print(f"first call in a new process with an empty cache: {cold:.2f} s (compiling); "
          f"in the next process: {warm:.2f} s (loading)")
    print(f"numba {numba.__version__}: {driver.THREADS} threads for frames of "
          f"{driver.PARALLEL_MIN_PIXELS / 1e6:.2f} Mpx or more, else 1; OpenCV {cv2.__version__} "
          f"(cv2.getNumThreads() {cv2.getNumThreads()}; its FAST runs on one); "
          f"{platform.machine()}, {os.cpu_count()} CPUs")
    print()

    frames = [(name, gray(name)) for name in IMAGES]
    frames.append(("1080p mosaic", mosaic([pixels for _, pixels in frames])))
    print(f"{'':20} | {'threads':>18} | {'1 thread':>18} | {'':8} | {'ratio, 1 thread':>28} |")
    print(f"{'frame':12} {'size':>11} {'t':>3} | {'kraft2008':>9} {'opencv':>8} | "
          f"{'kraft2008':>9} {'opencv':>8} | {'OpenCV':>8} | {'kraft2008':>15} {'opencv':>12} | "
          f"{'ns/px':>5} {'corners':>7}")
    for name, image in frames:
        height, width = image.shape
        rounds = args.rounds if height * width <= 512 * 512 else max(args.rounds // 4, 10)
        for threshold in THRESHOLDS:
            ours = cornerpipe.detect(image, threshold, preset="opencv")
            theirs = opencv_points(image, threshold)
            mine = sorted(zip(ours.y.tolist(), ours.x.tolist(), ours.score.tolist()))
            if mine != theirs:
                raise SystemExit(f"{name} t={threshold}: the opencv preset differs from OpenCV")
            ms = {key: value * 1e3 for key, value in
                  medians(contenders(image, threshold), rounds).items()}
            print(f"{name:12} {width:>5} x {height:<4} {threshold:>3} | {ms['kraft2008']:9.3f} "
                  f"{ms['opencv']:8.3f} | {ms['kraft2008-1']:9.3f} {ms['opencv-1']:8.3f} | "
                  f"{ms['cv2']:8.3f} | {ms['kraft2008-1'] / ms['cv2']:15.2f} "
                  f"{ms['opencv-1'] / ms['cv2']:12.2f} | "
                  f"{ms['opencv-1'] * 1e6 / (height * width):5.2f} {len(ours):7}")
    print()
    print("milliseconds: median per frame. kraft2008, opencv: cornerpipe.detect with that "
          "preset, on the driver's threads (several for frames of PARALLEL_MIN_PIXELS or more) "
          "and on one; OpenCV: FastFeatureDetector, nonmax on, TYPE_9_16 (one thread).")
    print("ratio: ours on one thread / OpenCV. ns/px: the opencv preset's time per pixel on "
          "one thread. "
          "corners: after NMS, opencv preset (equal to OpenCV's, checked).")


if __name__ == "__main__":
    main()
