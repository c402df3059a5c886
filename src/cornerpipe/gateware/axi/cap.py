"""The per-frame cap on the keypoint list."""

from amaranth.hdl import Module, Shape, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["KeypointCap"]


class KeypointCap(wiring.Component):
    """Passes at most ``limit`` keypoints of each frame (the first ones, in raster order)
    from ``i`` to ``o`` and drops the rest, then the frame's end beat, its ``count`` replaced
    by the number of keypoints sent; with ``capped`` 0 it passes them all.

    ``limit`` and ``capped`` must be the frame's own while any of the frame's beats is at the
    input (the IP queues MAX_KEYPOINTS and whether it is nonzero at each SOF, until the
    frame's end beat has left). ``dropped`` is 1 in each cycle a keypoint is dropped. A
    dropped beat is taken whatever ``o.ready`` says, so the cap never holds the processor
    back, and a reader that waits for ``o.valid`` before it raises ``o.ready`` (as AXI4-Stream
    allows) never waits on a dropped beat.

    The cap counts nothing itself: a keypoint beat's ``count`` (the keypoints before it in
    its frame, as the keypoint list sends it) says where it stands, and the keypoints sent are
    the first ones, so the beat whose count equals ``limit`` is the first to drop, and after
    a keypoint has passed, ``count + 1`` of them have been sent (the keypoint list's own
    ``count + 1``, which synthesis shares once the design is flattened). That equality of two
    registers (the count and the queued limit) decides the first beat to drop; a flag then
    drops the rest of the frame. The equality sits in the handshake: deciding from a
    register instead needed ``MAX_KEYPOINTS - 1`` worked out before the queue, whose carry
    chain cost more LUTs than the IP's goal left, while the equality here kept its Fmax goal
    (docs/ip.md).

    Latency: none, ``o`` is ``i`` gated; ``i.ready`` depends on ``o.ready``.
    """

    def __init__(self, layout):
        super().__init__({
            "i": In(stream.Signature(layout)),
            "o": Out(stream.Signature(layout)),
            "limit": In(Shape.cast(layout["count"].shape).width),
            "capped": In(1),
            "dropped": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        sent = Signal.like(self.i.payload.count)   # keypoints of the frame sent so far
        dropping = Signal()                         # the frame has reached its cap
        end = self.i.payload.end
        reached = self.capped & (self.i.payload.count == self.limit)
        passes = end | ~(dropping | reached)
        m.d.comb += [
            self.o.valid.eq(self.i.valid & passes),
            self.o.payload.eq(self.i.payload),
            self.i.ready.eq(self.o.ready | ~passes),
            self.dropped.eq(self.i.valid & ~passes),
        ]
        with m.If(end):
            m.d.comb += self.o.payload.count.eq(sent)
        with m.If(self.o.valid & self.o.ready):
            with m.If(end):
                m.d.sync += sent.eq(0)
            with m.Else():
                m.d.sync += sent.eq(self.i.payload.count + 1)
        with m.If(self.dropped):
            m.d.sync += dropping.eq(1)
        with m.If(self.i.valid & self.i.ready & end):
            m.d.sync += dropping.eq(0)
        return m
