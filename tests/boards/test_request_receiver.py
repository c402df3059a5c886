"""The request receiver in Amaranth's simulator: requests in as bytes with gaps, the pixels of
the frames it accepts and its orders to the transmitter out with stalls, one case of each
status (and of garbage, an info request and a header cut short) after another."""

import random

import numpy as np
import pytest
from stream_testing import get, put, simulate

from cornerpipe.boards import protocol
from cornerpipe.boards.protocol import FRAME, INFO_REQUEST, Status
from cornerpipe.boards.request_receiver import RequestReceiver
from unused_elaboratables import construction_error

MAX_WIDTH, MAX_HEIGHT, TIMEOUT = 16, 12, 64
PIXELS = np.random.default_rng(0).integers(0, 256, (7, 9), dtype=np.uint8)
GOOD = protocol.frame_request(3, PIXELS, 20)


def beats(pixels):
    """The processor's input beats for ``pixels``: (pixel, sof, eol)."""
    height, width = pixels.shape
    return [(int(pixels[y, x]), int(x == y == 0), int(x == width - 1))
            for y in range(height) for x in range(width)]


def flipped(request, index):
    broken = bytearray(request)
    broken[index] ^= 0x01
    return bytes(broken)


def frame(seq, status=0):
    """A frame's orders: at the start, the status known from the header (overflow only)."""
    return [(FRAME, seq, status & Status.OVERFLOW, 0), (FRAME, seq, status, 1)]


def refused(seq, status):
    return [(FRAME, seq, status, 1)]


def header(width, height, length=None):
    return protocol.request_bytes(FRAME, 4, width, height, 20, bytes(width * height),
                                  length=length)[:16]


cut_short = PIXELS.copy()
cut_short.flat[30:] = 0
#: name: (the bytes sent, whether the overflow input pulses before them, the orders, the
#: pixels that reach the processor, whether it is counted as an error).
CASES = {
    "garbage, then a frame": (b"\x00C\x13PCC" + GOOD, False, frame(3), beats(PIXELS), 0),
    "info": (protocol.info_request(8), False, [(INFO_REQUEST, 8, 0, 1)], [], 0),
    "bad header CRC": (flipped(GOOD[:16], 8), False, refused(3, Status.HEADER_CRC), [], 1),
    "info, bad CRC": (flipped(protocol.info_request(8), 3), False,
                      refused(9, Status.HEADER_CRC), [], 1),
    "bad payload CRC": (flipped(GOOD, len(GOOD) - 1), False, frame(3, Status.PAYLOAD_CRC),
                        beats(PIXELS), 1),
    "cut short": (GOOD[:16 + 30], False, frame(3, Status.TIMEOUT), beats(cut_short), 1),
    "too wide": (header(MAX_WIDTH + 1, 8), False, refused(4, Status.SIZE), [], 1),
    "too narrow": (header(6, 8), False, refused(4, Status.SIZE), [], 1),
    "too high": (header(8, MAX_HEIGHT + 1), False, refused(4, Status.SIZE), [], 1),
    "wrong length": (header(8, 8, length=65), False, refused(4, Status.LENGTH), [], 1),
    "unknown command": (protocol.request_bytes(0x51, 6), False, refused(6, Status.COMMAND),
                        [], 1),
    "header cut short": (GOOD[:10], False, [], [], 1),
    "overflow before": (GOOD, True, frame(3, Status.OVERFLOW), beats(PIXELS), 0),
}


@pytest.mark.parametrize("seed", [0, 1])
def test_each_request_gets_its_orders_and_its_pixels(seed):
    dut = RequestReceiver(max_width=MAX_WIDTH, max_height=MAX_HEIGHT, timeout=TIMEOUT)
    cases = list(CASES.values())
    pixels, orders, final = [], [], []
    done = [0]

    async def requests(ctx):
        rng = random.Random(seed)
        for sent, overflow, expected, *_ in cases:
            if overflow:
                ctx.set(dut.overflow, 1)
                await ctx.tick()
                ctx.set(dut.overflow, 0)
            await put(ctx, dut.i, sent, rng)
            if expected:                    # the next request once this one is answered
                while not done[-1]:
                    await ctx.tick()
                done.append(0)
            else:
                await ctx.tick().repeat(2 * TIMEOUT)
        await ctx.tick()
        final.extend(ctx.get(signal) for signal in (dut.width, dut.height, dut.threshold,
                                                    dut.errors, dut.busy))

    async def processor(ctx):
        total = sum(len(case[3]) for case in cases)
        got = await get(ctx, dut.o, total, random.Random(seed + 1))
        pixels.extend((beat.pixels[0], beat.sof, beat.eol) for beat in got)

    async def transmitter(ctx):
        rng = random.Random(seed + 2)
        for _ in range(sum(len(case[2]) for case in cases)):
            [beat] = await get(ctx, dut.order, 1, rng)
            orders.append((beat.kind, beat.seq, beat.status, beat.done))
            done[-1] = beat.done

    simulate(dut, requests, processor, transmitter, cycles=20_000)
    assert orders == [order for case in cases for order in case[2]]
    assert pixels == [beat for case in cases for beat in case[3]]
    # The last frame's settings, every refused or failed request counted, and idle.
    assert final == [9, 7, 20, sum(case[4] for case in cases), 0]


@pytest.mark.parametrize("timeout", [15, 16.0, True])
def test_the_timeout_is_checked(timeout):
    assert construction_error(RequestReceiver, max_width=16, max_height=16,
                              timeout=timeout) == (
        ValueError, f"timeout must be an integer of at least 16, not {timeout!r}")
