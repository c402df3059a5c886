"""The keypoint cap in Amaranth's simulator: the first ``limit`` keypoints of a frame pass
(all of them for a limit of 0, which the IP queues with ``capped`` 0), the rest are taken
and dropped, also while the reader holds its ready low, and the end beat counts what was
sent."""

import random

import pytest
from amaranth.hdl import Shape
from amaranth.sim import Simulator

from cornerpipe.gateware.axi.cap import KeypointCap
from cornerpipe.gateware.layouts import keypoint_layout
from cornerpipe.sim.codec import decode, encode
from unused_elaboratables import attributes

LAYOUT = keypoint_layout("sad", max_width=640, max_height=480)


def frame(corners):
    """A frame of the processor's keypoint list: ``corners`` keypoints, then the end beat."""
    beats = [{"x": 3 + index, "y": 5, "score": 100 + index, "count": index, "end": 0}
             for index in range(corners)]
    return beats + [{"x": 0, "y": 0, "score": 0, "count": corners, "end": 1}]


def run_cap(frames, limit, stalls=0.3, seed=1, waits_for_valid=False):
    """(what left the cap, the number of cycles ``dropped`` was high). ``limit``: one for
    every frame, or a list of one per frame, each set (with ``last`` and ``capped``, as the
    IP queues them) in the cycle its frame's first beat is offered, as the IP's queue of caps
    may change at the end beat of the frame before.
    ``waits_for_valid``: the reader raises its ready only in the cycle after it saw
    ``o.valid``, as an AXI4-Stream slave may."""
    dut = KeypointCap(LAYOUT)
    sent, dropped = [], [0]
    limits = limit if isinstance(limit, list) else [limit] * len(frames)
    beats = [(encode(LAYOUT, beat), limits[index] if number == 0 else None)
             for index, beats in enumerate(frames) for number, beat in enumerate(beats)]
    ends = sum(1 for beats in frames)

    async def producer(ctx):
        rng = random.Random(seed)
        for beat, frame_limit in beats:
            if frame_limit is not None:
                ctx.set(dut.limit, frame_limit)
                ctx.set(dut.last, (frame_limit - 1) % (1 << len(dut.last)))
                ctx.set(dut.capped, frame_limit != 0)
            while rng.random() < stalls:
                ctx.set(dut.i.valid, 0)
                await ctx.tick()
            ctx.set(dut.i.payload.as_value(), beat)
            ctx.set(dut.i.valid, 1)
            while True:
                *_, ready, drop = await ctx.tick().sample(dut.i.ready, dut.dropped)
                dropped[0] += drop
                if ready:
                    break
        ctx.set(dut.i.valid, 0)

    async def consumer(ctx):
        rng = random.Random(seed + 1)
        saw_valid = False
        # Bounded, so that a cap that waits for a ready which never comes fails, not hangs.
        for _ in range(100 * len(beats) + 100):
            if sum(beat["end"] for beat in sent) == ends:
                break
            ctx.set(dut.o.ready, saw_valid if waits_for_valid else rng.random() >= stalls)
            *_, valid, ready, payload = await ctx.tick().sample(
                dut.o.valid, dut.o.ready, dut.o.payload.as_value())
            saw_valid = valid and not ready
            if valid and ready:
                sent.append(decode(LAYOUT, payload))

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(producer, background=True)   # done once the reader has every frame
    sim.add_testbench(consumer)
    sim.run()
    return sent, dropped[0]


@pytest.mark.parametrize("limit", [0, 1, 3, 5, 9])
def test_the_first_keypoints_pass_and_the_rest_are_dropped(limit):
    frames = [frame(5), frame(0), frame(7)]
    sent, dropped = run_cap(frames, limit)
    expected, drops = [], 0
    for beats in frames:
        *keypoints, end = beats
        kept = keypoints if limit == 0 else keypoints[:limit]
        drops += len(keypoints) - len(kept)
        expected += kept + [{**end, "count": len(kept)}]
    assert sent == expected
    assert dropped == drops


def test_limit_is_as_wide_as_the_count():
    [limit] = attributes(KeypointCap, ["limit"], layout=LAYOUT)
    assert len(limit) == Shape.cast(LAYOUT["count"].shape).width == 19


def test_a_reader_that_waits_for_valid_still_gets_every_frame():
    # Dropped beats are never offered on o, so they must be taken without the reader's ready.
    frames = [frame(6), frame(2), frame(4)]
    sent, dropped = run_cap(frames, limit=2, waits_for_valid=True)
    assert [beat["count"] for beat in sent if beat["end"]] == [2, 2, 2]
    assert sum(1 for beat in sent if not beat["end"]) == 6
    assert dropped == 4 + 0 + 2


@pytest.mark.parametrize("stalls", [0.0, 0.3])
def test_each_frame_is_capped_by_its_own_limit(stalls):
    # Each limit is set as its frame's first beat is offered, with no stall in between when
    # stalls is 0: the first keypoint's test must read that limit, not one from before.
    frames = [frame(5), frame(4), frame(6), frame(3), frame(2), frame(7)]
    limits = [1, 3, 0, 2, 1, 4]
    sent, dropped = run_cap(frames, limits, stalls=stalls)
    counts = [beat["count"] for beat in sent if beat["end"]]
    assert counts == [1, 3, 6, 2, 1, 4]
    assert dropped == (5 - 1) + (4 - 3) + 0 + (3 - 2) + (2 - 1) + (7 - 4)
    expected_keypoints = [beat for beats, cap in zip(frames, limits)
                          for beat in (beats[:-1] if cap == 0 else beats[:-1][:cap])]
    assert [beat for beat in sent if not beat["end"]] == expected_keypoints
