"""The per-frame cap on the keypoint list."""

from amaranth.hdl import Module, Shape, Signal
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
        first = Signal(init=1)        # the next beat is the frame's first
        unlimited = Signal()          # the frame's limit is 0
        exhausted = Signal()          # the frame has sent its limit
        end = self.i.payload.end
        passes = end | first | unlimited | ~exhausted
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
                m.d.sync += [sent.eq(0), first.eq(1)]
            with m.Else():
                m.d.sync += [sent.eq(sent + 1), first.eq(0),
                             exhausted.eq(sent + 1 == self.limit)]
                with m.If(first):
                    m.d.sync += unlimited.eq(self.limit == 0)
        return m
