"""The reply transmitter in Amaranth's simulator: orders and keypoints in with gaps, reply bytes
out with stalls, each reply the bytes :func:`protocol.reply_bytes` makes (the host's reading
of the protocol, its CRC included)."""

import random

import pytest
from stream_testing import put, simulate

from cornerpipe.boards import protocol
from cornerpipe.boards.protocol import FRAME, INFO_REQUEST, Status
from cornerpipe.boards.reply_transmitter import ReplyTransmitter
from cornerpipe.gateware.processor import ProcessorConfig

CONFIG = ProcessorConfig.create(max_width=16, max_height=16, keypoints=True)
INFO = dict(version=1, arc_length=9, score=0, nms=1, ties=0, lanes=1, max_width=16,
            max_height=16, fifo_depth=4, clock_hz=12_000_000, baud=3_000_000)
ERRORS = 0x1234


def order(kind, seq, status=0, done=1):
    return dict(kind=kind, seq=seq, status=status, done=done)


def record(x, y, score):
    return dict(x=x, y=y, score=score, end=0, count=0, dropped=0)


def end(count, dropped=0):
    return dict(x=0, y=0, score=0, end=1, count=count, dropped=dropped)


KEYPOINTS = [(3, 4, 100), (10, 4, 7), (5, 9, 255)]
#: (orders, the buffer's beats, the reply) for one request each.
CASES = {
    "frame": ([order(FRAME, 5, Status.OVERFLOW, done=0), order(FRAME, 5, Status.OVERFLOW)],
              [record(*k) for k in KEYPOINTS] + [end(4, dropped=1)],
              protocol.reply_bytes(FRAME, 5, records=KEYPOINTS, status=Status.OVERFLOW,
                                   count=4, dropped=1, errors=ERRORS)),
    "no keypoints, bad payload": (
        [order(FRAME, 0xFF, done=0), order(FRAME, 0xFF, Status.PAYLOAD_CRC)], [end(0)],
        protocol.reply_bytes(FRAME, 0xFF, status=Status.PAYLOAD_CRC, errors=ERRORS)),
    "refused": ([order(FRAME, 9, Status.SIZE | Status.LENGTH)], [],
                protocol.reply_bytes(FRAME, 9, status=Status.SIZE | Status.LENGTH,
                                     errors=ERRORS)),
    "info": ([order(INFO_REQUEST, 1)], [],
             protocol.reply_bytes(INFO_REQUEST, 1, info=dict(INFO, errors=ERRORS))),
}


@pytest.mark.parametrize("seed", [0, 1])
def test_replies_are_the_protocol_s_bytes(seed):
    dut = ReplyTransmitter(CONFIG, info=INFO)
    cases = list(CASES.values())
    replies, taken = [], []

    async def orders(ctx):
        ctx.set(dut.errors, ERRORS)
        rng = random.Random(seed)
        for beats, _, _ in cases:
            await put(ctx, dut.order, beats, rng)

    async def records(ctx):
        rng = random.Random(seed + 1)
        for index, (_, beats, _) in enumerate(cases):
            await put(ctx, dut.records, beats, rng)
            while len(replies) <= index:            # the next frame's after this reply
                await ctx.tick()

    async def link(ctx):
        """The reply bytes, and how many had gone when each ``done`` order was taken."""
        rng = random.Random(seed + 2)
        for *_, reply in cases:
            got = []
            while len(got) < len(reply):
                ready = rng.random() >= 0.3
                ctx.set(dut.o.ready, ready)
                *_, valid, byte, done, order_valid, order_ready = await ctx.tick().sample(
                    dut.o.valid, dut.o.payload, dut.order.payload.done, dut.order.valid,
                    dut.order.ready)
                got += [byte] if ready and valid else []
                if done and order_valid and order_ready:
                    taken.append(len(got))
            replies.append(bytes(got))

    simulate(dut, orders, records, link, cycles=5000)
    assert replies == [reply for *_, reply in cases]
    # The receiver may take the next request only once the whole reply has gone.
    assert taken == [len(reply) for *_, reply in cases]
