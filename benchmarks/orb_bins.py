#!/usr/bin/env python3
"""What the number of orientation bins costs a tracker, and how the bins agree with OpenCV's.

Run: .venv/bin/python benchmarks/orb_bins.py [--bins 32,64,128,256] [--pictures]

First the share of matches that survive RANSAC (median over frames) when cornerpipe's tracker
follows the camera of tests/test_tracking.py (scikit-image's astronaut moved along
cornerpipe.tracking.synthetic.moving_camera's path, 100 frames of 640 x 480, noise sigma 3,
seed 2) with OpenCV's one-level ORB keypoints described by ``cv2.ORB.compute`` at each
keypoint's angle moved to the centre of its bin, for each bin count asked; beside them
OpenCV's ORB as it is, and cornerpipe's own features (orb.BINS bins), which equal the column
of that bin count. Then, with --pictures, on every picture of Debian's opencv-doc examples
(where installed) at thresholds 12, 20 and 40: how many of cornerpipe's keypoints have a bin
other than that of OpenCV's angle, and how many descriptors differ from ``orb.compute`` at
the bins' angles (none should).
"""

import argparse
import glob
import statistics

import cv2
import numpy as np
import skimage.data
from PIL import Image

import cornerpipe
from cornerpipe import orb
from cornerpipe.tracking import DEFAULT_MAX_FEATURES, Features, orb_reference, track
from cornerpipe.tracking.synthetic import moving_camera

PICTURES = "/usr/share/doc/opencv-doc/examples/data"


def binned(bins, max_features=DEFAULT_MAX_FEATURES):
    """OpenCV's one-level ORB with each keypoint's angle moved to its bin's centre."""
    detector = cv2.ORB_create(nfeatures=max_features, nlevels=1, fastThreshold=20,
                              edgeThreshold=31)
    width = 360 / bins

    def extract(pixels):
        keypoints = [cv2.KeyPoint(k.pt[0], k.pt[1], k.size,
                                  (np.floor(k.angle / width) + 0.5) * width, k.response,
                                  k.octave)
                     for k in detector.detect(pixels, None)]
        keypoints, descriptors = detector.compute(pixels, keypoints)
        return Features(np.array([k.pt for k in keypoints], np.float32).reshape(-1, 2),
                        descriptors)
    return extract


def inlier_share(frames, extractor):
    records = list(track(frames, extractor=extractor))[1:]
    return statistics.median(record["inliers"] / max(record["matches"], 1)
                             for record in records)


def pictures():
    disagree = differ = keypoints = 0
    names = sorted(glob.glob(f"{PICTURES}/*.jpg") + glob.glob(f"{PICTURES}/*.png"))
    images = [image for image in (cv2.imread(name, cv2.IMREAD_GRAYSCALE) for name in names)
              if image is not None]
    for image in images:
        for threshold in (12, 20, 40):
            found = cornerpipe.features(image, threshold)
            if not len(found):
                continue
            detector = cv2.ORB_create(nfeatures=10 ** 7, nlevels=1, fastThreshold=threshold)
            theirs = {(int(k.pt[0]), int(k.pt[1])): k.angle
                      for k in detector.detect(image, None)}
            _, descriptors = detector.compute(image, found.to_cv_keypoints())
            keypoints += len(found)
            differ += int((descriptors != found.descriptors).any(axis=1).sum())
            angles = np.array([theirs[point] for point in zip(found.x.tolist(),
                                                               found.y.tolist())])
            their_bins = (angles // orb.BIN_DEGREES).astype(int) % orb.BINS
            disagree += int((their_bins != found.angle // np.float32(orb.BIN_DEGREES)).sum())
    print(f"{len(images)} pictures of {PICTURES} at t = 12, 20, 40: {keypoints} keypoints, "
          f"{disagree} in another bin than OpenCV's angle's, {differ} descriptors other than "
          f"orb.compute's at the bins' angles")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bins", default="32,64,128,256",
                        help="the bin counts to try (default %(default)s)")
    parser.add_argument("--pictures", action="store_true",
                        help=f"also compare with OpenCV on the pictures of {PICTURES}")
    args = parser.parse_args()
    astronaut = np.asarray(Image.fromarray(skimage.data.astronaut()).convert("L"))
    frames = [frame for frame, _ in moving_camera(astronaut, frames=100, size=(640, 480),
                                                  noise=3.0, seed=2)]
    print("median share of matches that survive RANSAC, 100 frames of 640 x 480:")
    print(f"  OpenCV ORB, one level, its own angles   {inlier_share(frames, orb_reference(1)):.4f}")
    for bins in (int(text) for text in args.bins.split(",")):
        print(f"  OpenCV ORB, angles in {bins:4d} bins          "
              f"{inlier_share(frames, binned(bins)):.4f}")
    print(f"  cornerpipe ({orb.BINS} bins)                   {inlier_share(frames, None):.4f}")
    if args.pictures:
        pictures()


if __name__ == "__main__":
    main()
