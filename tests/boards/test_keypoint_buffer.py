"""The keypoint buffer in Amaranth's simulator: keypoints in with gaps, out with stalls, then
the frame's end with its counts; a buffer that fills drops and counts the rest."""

import random

import pytest
from stream_testing import get, put, simulate

from cornerpipe.boards.keypoint_buffer import KeypointBuffer
from cornerpipe.gateware.processor import ProcessorConfig
from unused_elaboratables import construction_error

CONFIG = ProcessorConfig.create(max_width=16, max_height=16, keypoints=True)


def keypoints(count, seed):
    """``count`` keypoints of one frame and its end beat, as the processor lists them."""
    rng = random.Random(seed)
    beats = [dict(x=rng.randrange(16), y=rng.randrange(16), score=rng.randrange(256),
                  count=index, end=0) for index in range(count)]
    return beats + [dict(x=15, y=15, score=0, count=count, end=1)]


async def taken(ctx, got, index):
    """Wait until frame ``index`` is all out, end beat and all: as on the board, where the
    next frame starts only after the reply, the next frame's keypoints come after that."""
    while len(got) <= index:
        await ctx.tick()


def fields(beat):
    return (beat.x, beat.y, beat.score) if not beat.end else ("end", beat.count, beat.dropped)


def expected(frame, dropped=0):
    kept = frame[:len(frame) - 1 - dropped]
    return ([(k["x"], k["y"], k["score"]) for k in kept]
            + [("end", len(frame) - 1, dropped)])


@pytest.mark.parametrize("seed", [1, 2])
def test_keypoints_then_the_end_with_gaps_and_stalls(seed):
    dut = KeypointBuffer(CONFIG, fifo_depth=4)
    frames = [keypoints(9, seed), keypoints(0, seed), keypoints(3, seed + 10)]
    got = []

    async def producer(ctx):
        rng = random.Random(seed)
        for index, frame in enumerate(frames):
            await put(ctx, dut.i, frame, rng, gaps=0.6)
            await taken(ctx, got, index)

    async def consumer(ctx):
        rng = random.Random(seed + 1)
        for frame in frames:
            got.append([fields(beat) for beat in await get(ctx, dut.o, len(frame), rng)])

    simulate(dut, producer, consumer, cycles=2000)
    assert got == [expected(frame) for frame in frames]


def test_a_full_buffer_drops_and_counts_until_the_end_is_taken():
    dut = KeypointBuffer(CONFIG, fifo_depth=4)
    crowded, sparse = keypoints(11, 3), keypoints(2, 4)
    got = []

    async def producer(ctx):
        await put(ctx, dut.i, crowded, random.Random(0), gaps=0)
        await taken(ctx, got, 0)
        await put(ctx, dut.i, sparse, random.Random(1), gaps=0)

    async def consumer(ctx):
        rng = random.Random(2)
        await ctx.tick().repeat(30)                 # the link is busy: nothing taken
        got.append([fields(beat) for beat in await get(ctx, dut.o, 5, rng)])
        got.append([fields(beat) for beat in await get(ctx, dut.o, 3, rng)])

    simulate(dut, producer, consumer, cycles=2000)
    assert got == [expected(crowded, dropped=7), expected(sparse)]


@pytest.mark.parametrize("depth, message", [
    (1, "fifo_depth must be an integer of at least 2, not 1"),
    (True, "fifo_depth must be an integer of at least 2, not True"),
    (1 << 16, "fifo_depth must be below 65536, not 65536"),
])
def test_the_depth_is_checked(depth, message):
    assert construction_error(KeypointBuffer, config=CONFIG, fifo_depth=depth) == (
        ValueError, message)
