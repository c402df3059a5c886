"""The per-frame cap on the keypoint list."""

from amaranth.hdl import Module, Mux, Shape, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["KeypointCap"]


class KeypointCap(wiring.Component):
    """Passes at most ``limit`` keypoints of each frame (the first ones, in raster order; 0 =
    no cap) from ``i`` to ``o`` and drops the rest, then the frame's end beat, its ``count``
    replaced by the number of keypoints sent.

    ``limit`` is read when a frame's first beat is taken, and must be the frame's own until
    then (the IP queues each frame's limit from its SOF). ``dropped`` is 1 in each cycle a
    keypoint is dropped. A dropped beat is taken whatever ``o.ready`` says, so the cap never
    holds the processor back.

    Whether a beat passes is decided by registers alone (the frame's first keypoint always
    passes, later ones until the count sent reaches the limit), so no comparison of counts
    sits between the processor's stream and the output's handshake.

    Latency: none, ``o`` is ``i`` gated; ``i.ready`` depends on ``o.ready``.
    """

    def __init__(self, layout):
        super().__init__({
            "i": In(stream.Signature(layout)),
            "o": Out(stream.Signature(layout)),
            "limit": In(Shape.cast(layout["count"].shape).width),
            "dropped": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        sent = Signal.like(self.i.payload.count)
        # sent + 1, kept in a register of its own, so that whether a beat exhausts the limit
        # is an equality of two registers, not an adder and then a comparison.
        sent_after = Signal.like(sent, init=1)
        first = Signal(init=1)        # the next beat is the frame's first
        unlimited = Signal()          # the frame's limit is 0
        # The frame has sent its limit: the beats before its end beat are dropped. One
        # register, so that the processor's keypoint ready is one gate of it, the end flag
        # and the output's ready.
        dropping = Signal()
        end = self.i.payload.end
        passes = end | ~dropping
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
                m.d.sync += [sent.eq(0), sent_after.eq(1), first.eq(1), dropping.eq(0)]
            with m.Else():
                # The frame's first keypoint always passes, and reads the frame's limit.
                now_unlimited = Mux(first, self.limit == 0, unlimited)
                m.d.sync += [sent.eq(sent_after), sent_after.eq(sent_after + 1), first.eq(0),
                             unlimited.eq(now_unlimited),
                             dropping.eq(~now_unlimited & (sent_after == self.limit))]
        return m
