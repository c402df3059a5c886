"""A batch end to end: images/s of ``cornerpipe detect FOLDER --csv`` against a plain OpenCV
script, measured in one run.

Run: .venv/bin/python benchmarks/batch.py [--images 500] [--rounds 3] [--jobs N]

The pictures: ``--images`` 512 x 512 gray PNGs made from scikit-image's pictures (camera,
astronaut, grass, brick, gravel, moon), each shifted by a different amount so that no two files
are the same. Both contenders read every file, detect FAST corners with the same parameters
(the ``opencv`` preset at t = 20: FAST-9, OpenCV's score, 3 x 3 NMS) and write one CSV row
per corner:

- cornerpipe: ``cornerpipe.cli.main(["detect", FOLDER, "--preset", "opencv", "-t", "20",
  "--csv", FILE, "--quiet", "--jobs", N])``, in this process (the CPU kernel warmed up first,
  as a second run of the command would find it);
- OpenCV: ``cv2.imread(path, cv2.IMREAD_GRAYSCALE)`` and
  ``cv2.FastFeatureDetector_create(20, True, TYPE_9_16).detect`` in a
  ``multiprocessing.Pool(N)`` (created inside the timing, ``imap`` in order, chunks of 8), the
  parent writing the CSV with the csv module.

N is every CPU unless ``--jobs`` says otherwise. Each round runs both, in alternating order;
the figures are medians over the rounds. Before timing, the two CSVs of one run are checked to
hold the same corners.
"""

import argparse
import csv
import multiprocessing
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import skimage.data
from PIL import Image

from cornerpipe.batch import default_jobs
from cornerpipe.cli import main
from cornerpipe.cli.options import positive_int
from cornerpipe.cpu import warm_up

THRESHOLD = 20
SOURCES = ("camera", "astronaut", "grass", "brick", "gravel", "moon")


def gray(name):
    picture = getattr(skimage.data, name)()
    if picture.ndim == 3:
        picture = np.asarray(Image.fromarray(picture).convert("L"))
    return picture


def make_pictures(folder, count):
    sources = [gray(name) for name in SOURCES]
    for index in range(count):
        shifted = np.roll(sources[index % len(sources)], 7 * index, axis=index % 2)
        Image.fromarray(np.ascontiguousarray(shifted)).save(folder / f"p{index:04d}.png")
    return sorted(folder.iterdir())


def opencv_detect(path):
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    detector = cv2.FastFeatureDetector_create(THRESHOLD, True,
                                              cv2.FAST_FEATURE_DETECTOR_TYPE_9_16)
    return str(path), [(int(k.pt[0]), int(k.pt[1]), int(k.response))
                       for k in detector.detect(image)]


def run_opencv(paths, output, jobs):
    with multiprocessing.Pool(jobs) as pool, open(output, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["image", "x", "y", "score"])
        for name, points in pool.imap(opencv_detect, paths, chunksize=8):
            writer.writerows((name, x, y, s) for x, y, s in sorted(points,
                                                                   key=lambda p: (p[1], p[0])))


def run_cornerpipe(folder, output, jobs):
    status = main(["detect", str(folder), "--preset", "opencv", "-t", str(THRESHOLD), "--csv",
                   str(output), "--quiet", "--jobs", str(jobs)])
    assert status == 0, status


def corner_sets(output):
    with open(output, newline="") as file:
        rows = list(csv.reader(file))[1:]
    found = {}
    for name, x, y, score in rows:
        found.setdefault(name, set()).add((int(x), int(y), int(score)))
    return found


def main_(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--images", type=positive_int, default=500)
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--jobs", type=positive_int, default=default_jobs())
    args = parser.parse_args(argv)
    warm_up()
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        folder = work / "pictures"
        folder.mkdir()
        paths = make_pictures(folder, args.images)
        ours, theirs = work / "cornerpipe.csv", work / "opencv.csv"
        run_cornerpipe(folder, ours, args.jobs)
        run_opencv(paths, theirs, args.jobs)
        assert corner_sets(ours) == corner_sets(theirs), "the two CSVs differ"
        timings = {"cornerpipe": [], "opencv": []}
        for round_ in range(args.rounds):
            order = [("cornerpipe", lambda: run_cornerpipe(folder, ours, args.jobs)),
                     ("opencv", lambda: run_opencv(paths, theirs, args.jobs))]
            for name, run in (order if round_ % 2 == 0 else order[::-1]):
                start = time.perf_counter()
                run()
                timings[name].append(time.perf_counter() - start)
    rates = {name: args.images / statistics.median(seconds) for name, seconds in timings.items()}
    print(f"{args.images} pictures of 512 x 512, {args.jobs} jobs, {args.rounds} rounds, "
          f"{os.cpu_count()} CPUs, Python {sys.version.split()[0]}, OpenCV {cv2.__version__}")
    for name, rate in rates.items():
        runs = ", ".join(f"{args.images / s:.0f}" for s in timings[name])
        print(f"  {name:<11} {rate:7.0f} images/s (median; rounds: {runs})")
    print(f"  ratio cornerpipe / opencv: {rates['cornerpipe'] / rates['opencv']:.2f}")


if __name__ == "__main__":
    main_()
