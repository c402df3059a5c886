"""ORB's smoothing in gateware (stages/orb_blur.py) against cornerpipe.orb.blur, the float32
filter OpenCV's ORB runs, on every pixel whose 7 x 7 neighbourhood is inside the frame, bit for
bit; at 1, 2 and 4 lanes, with gaps and stalls.

The pictures are a real crop and two made to reach float32's roundings where they bite: every
pixel 255 (the row sums at their largest, 24 significant bits of 35) and noise of 0 and 255
only, whose sums sit on many ties of the final rounding's halves.
"""

import numpy as np
import pytest

from cornerpipe import orb
from cornerpipe.gateware.layouts import beat_layout
from cornerpipe.gateware.stages.orb_blur import OrbBlur
from cornerpipe.sim.amaranth import StreamSink, StreamSource, pauses, run_bench, stall_rule
from cornerpipe.sim.codec import decode, encode
from real_images import photo_crop

WIDTH, HEIGHT = 24, 12


def pictures():
    rng = np.random.default_rng(7)
    return {
        "camera": np.ascontiguousarray(photo_crop("camera")[100:100 + HEIGHT, 200:200 + WIDTH]),
        "white": np.full((HEIGHT, WIDTH), 255, dtype=np.uint8),
        "binary noise": (rng.integers(0, 2, (HEIGHT, WIDTH)) * 255).astype(np.uint8),
        "noise": rng.integers(0, 256, (HEIGHT, WIDTH), dtype=np.uint8),
    }


def beats(image, lanes):
    height, width = image.shape
    layout = beat_layout(lanes)
    words = []
    for y in range(height):
        for start in range(0, width, lanes):
            # As the front end tags them: every lane of a line's last beat ends it.
            tags = [{"line_end": int(start + lanes == width), "interior": 0, "emit": 0,
                     "sof": int(y == 0 and start + lane == 0), "eol": 0, "eof": 0}
                    for lane in range(lanes)]
            words.append(encode(layout, {"pixels": image[y, start:start + lanes].tolist(),
                                         "threshold": 0, "tags": tags}))
    return words


def smoothed(words, lanes):
    """The pixels of the output beats of frames of WIDTH x HEIGHT, by frame, line and column:
    each beat's are 3 lines and beats_behind(3, lanes) beats behind its own position."""
    per_line, behind = WIDTH // lanes, -(-orb.BLUR_RADIUS // lanes)
    pixels = {}
    for index, word in enumerate(words):
        position = index - orb.BLUR_RADIUS * per_line - behind
        if position >= 0:
            frame, beat = divmod(position, per_line)
            frame, y = divmod(frame, HEIGHT)
            for lane, value in enumerate(decode(beat_layout(lanes), word)["pixels"]):
                pixels[frame, y, beat * lanes + lane] = value
    return pixels


@pytest.mark.parametrize("lanes, stalls", [(1, 0.0), (2, 0.3), (4, 0.3)])
def test_orb_blur_is_opencv_float_blur(lanes, stalls):
    dut = OrbBlur(max_width=32, lanes=lanes)
    images = pictures()
    # A last frame brings the pixels of the one before it out.
    words = [word for image in [*images.values(), images["white"]]
             for word in beats(image, lanes)]
    source = StreamSource(dut.i, words, pause=pauses(stalls, lanes), seed=lanes)
    sink = StreamSink(dut.o, pause=pauses(stalls, lanes + 1), count=len(words))
    run = run_bench(dut, source, sink, checks=[stall_rule(dut)])
    if not stalls:
        assert {out - into for into, out in zip(run.accepted, run.delivered)} == {dut.latency}
    got, r = smoothed(run.outputs, lanes), orb.BLUR_RADIUS
    for frame, (name, image) in enumerate(images.items()):
        want = orb.blur(image)
        wrong = [(x, y, got[frame, y, x], want[y, x]) for y in range(r, HEIGHT - r)
                 for x in range(r, WIDTH - r) if got[frame, y, x] != want[y, x]]
        assert not wrong, f"{name}: (x, y, gateware, orb.blur) {wrong[:5]}"
