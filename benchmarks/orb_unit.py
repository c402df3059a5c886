"""The processor's ORB unit (docs/spec.md, "ORB features in the processor"): the cycles its
back takes for a keypoint's pairs in each orientation bin, and how many keypoints it keeps
on real crops, in Verilator, against the golden model's.

Run: .venv/bin/python benchmarks/orb_unit.py [--thresholds 20,30,60]

The pairs' cycles follow the unit's rule (stages/orb_features.py, _Sampler): the pairs two
at a time, both in one cycle where their four points need no ring row at two memory words,
else one after the other, and a pair whose two points need one row at two words over two
cycles. The crops are 256 x 96 (camera) at one lane, edge 31; every keypoint that comes out
is checked against the model's at its position.
"""

import argparse
import statistics

import numpy as np
import skimage.data

from cornerpipe import model, orb, spec
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.sim.codec import decode_keypoints, frame_beats, split_keypoint_frames
from cornerpipe.sim.verilator import run_verilator

WIDTH, HEIGHT, EDGE = 256, 96, 31


def pair_cycles(pattern, lanes=1, x=0):
    """Cycles of the back's pairs for one bin's turned pattern, a keypoint at column ``x``."""
    def clash(p, q):
        return p[1] == q[1] and (x + p[0]) // lanes != (x + q[0]) // lanes
    cycles = 0
    for first, second in zip(pattern[0::2], pattern[1::2]):
        a0, b0, a1, b1 = (*first, *second)
        split0, split1 = clash(a0, b0), clash(a1, b1)
        across = any(clash(p, q) for p in (a0, b0) for q in (a1, b1))
        if not (split0 or split1 or across):
            cycles += 1
        else:
            cycles += (2 if split0 else 1) + (2 if split1 else 1)
    return cycles


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--thresholds", default="20,30,60")
    args = parser.parse_args()
    thresholds = [int(value) for value in args.thresholds.split(",")]

    cycles = [pair_cycles(orb.ROTATED_PATTERN[k].tolist()) for k in range(orb.BINS)]
    print(f"pairs' cycles over the {orb.BINS} bins: mean {statistics.mean(cycles):.1f}, "
          f"most {max(cycles)}, least {min(cycles)}")

    crop = np.ascontiguousarray(skimage.data.camera()[100:100 + HEIGHT, 100:100 + WIDTH])
    config = ProcessorConfig.create(max_width=WIDTH, max_height=HEIGHT, preset="opencv",
                                    harris=True, orb=True)
    beats, settings = [], {}
    for threshold in thresholds:
        settings[len(beats)] = (threshold, WIDTH, HEIGHT, EDGE)
        beats += frame_beats(crop, 1)
    run = run_verilator(config, beats, settings, idle_limit=20_000)
    print(f"camera {WIDTH} x {HEIGHT}, edge {EDGE}, 1 lane ({run.cycles} cycles for "
          f"{len(thresholds)} frames)")
    print(f"{'threshold':>9} {'model':>6} {'kept':>5} {'exact':>6}")
    for threshold, listing in zip(thresholds, split_keypoint_frames(run.keypoints, config)):
        params = spec.resolve_params(threshold, "opencv")
        want = model.reference_features(crop, params, EDGE)
        got = decode_keypoints(listing, crop.shape, config, params)
        index = {(x, y): k for k, (x, y) in enumerate(zip(want.x, want.y))}
        exact = sum(
            (x, y) in index and got.angle[k] == want.angle[index[x, y]]
            and (got.descriptors[k] == want.descriptors[index[x, y]]).all()
            and got.harris[k] == want.harris[index[x, y]]
            for k, (x, y) in enumerate(zip(got.x, got.y)))
        print(f"{threshold:>9} {len(want):>6} {len(got):>5} {exact:>6}")


if __name__ == "__main__":
    main()
