"""The per-frame cap on the keypoint list."""

from amaranth.hdl import Module, Mux, Shape, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["KeypointCap"]


class KeypointCap(wiring.Component):
    """Passes at most ``limit`` keypoints of each frame (the first ones, in raster order)
    from ``i`` to ``o`` and drops the rest, then the frame's end beat, its ``count`` replaced
    by the number of keypoints sent; with ``capped`` 0 it passes them all.

    ``limit``, ``last`` (``limit - 1``, the count of the last keypoint that passes) and
    ``capped`` must be the frame's own while any of the frame's beats is at the input (the IP
    queues MAX_KEYPOINTS, MAX_KEYPOINTS - 1 and whether it is nonzero at each SOF, until the
    frame's end beat has left). ``dropped`` is 1 in each cycle a keypoint is dropped. A
    dropped beat is taken whatever ``o.ready`` says, so the cap never holds the processor
    back, and a reader that waits for ``o.valid`` before it raises ``o.ready`` (as AXI4-Stream
    allows) never waits on a dropped beat.

    The cap counts nothing itself: a keypoint beat's ``count`` (the keypoints before it in
    its frame, as the keypoint list sends it) says where it stands, and the keypoints sent are
    the first ones, so the beat whose count equals ``limit`` is the first to drop, and the end
    beat's count is the frame's keypoints, of which ``limit`` were sent if any was dropped.
    Whether the beat at the input has reached the limit is a flag worked out a cycle ahead:
    when a keypoint is taken, the next one's count is ``count + 1``, so the flag is raised
    where ``count`` equals ``last``, and it stays up for the rest of the frame. An end beat
    lowers the flag: the next frame's first count is 0, which reaches no limit that caps
    (``capped`` 1 needs ``limit`` >= 1; the IP's ``capped`` is MAX_KEYPOINTS != 0).

    The flag keeps the comparison of the count with the limit out of the handshake, and
    ``last`` comes from the queue as a register, so that the flag's equality reads two
    registers (docs/ip.md, "Resources and Fmax" and "Where the code argued against the plan",
    has the placements that chose this).

    Latency: none, ``o`` is ``i`` gated; ``i.ready`` depends on ``o.ready``.
    """

    def __init__(self, layout):
        super().__init__({
            "i": In(stream.Signature(layout)),
            "o": Out(stream.Signature(layout)),
            "limit": In(Shape.cast(layout["count"].shape).width),
            "last": In(Shape.cast(layout["count"].shape).width),
            "capped": In(1),
            "dropped": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        end = self.i.payload.end
        count = self.i.payload.count
        over = Signal()       # the beat at the input has count >= limit
        dropping = self.capped & over
        passes = end | ~dropping
        m.d.comb += [
            self.o.valid.eq(self.i.valid & passes),
            self.o.payload.eq(self.i.payload),
            self.i.ready.eq(self.o.ready | ~passes),
            self.dropped.eq(self.i.valid & ~passes),
        ]
        with m.If(end & dropping):
            m.d.comb += self.o.payload.count.eq(self.limit)
        # The flag's next value with the equality one gate from the register: while the flag
        # is up only an end beat taken lowers it, and while it is down every beat passes, so
        # a beat is taken when the reader takes it, and the flag rises on a keypoint whose
        # count is ``last``. (As ``If(i.valid & i.ready)``, the handshake's terms came after
        # the equality.)
        moves = self.i.valid & self.o.ready
        m.d.sync += over.eq(Mux(over, ~(end & moves), moves & ~end & (count == self.last)))
        return m
