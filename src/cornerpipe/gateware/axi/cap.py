"""The per-frame cap on the keypoint list."""

from amaranth.hdl import Module, Shape, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["KeypointCap"]


class KeypointCap(wiring.Component):
    """Passes at most ``limit`` keypoints of each frame (the first ones, in raster order; 0 =
    no cap) from ``i`` to ``o`` and drops the rest, then the frame's end beat, its ``count``
    replaced by the number of keypoints sent.

    ``limit`` must hold still through a frame (the IP latches it at the frame's SOF).
    ``dropped`` is 1 in each cycle a keypoint is dropped. A dropped beat is taken whatever
    ``o.ready`` says, so the cap never holds the processor back.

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
        end = self.i.payload.end
        passes = end | (self.limit == 0) | (sent < self.limit)
        m.d.comb += [
            self.o.valid.eq(self.i.valid & passes),
            self.o.payload.eq(self.i.payload),
            self.i.ready.eq(self.o.ready | ~passes),
            self.dropped.eq(self.i.valid & ~passes),
        ]
        with m.If(end):
            m.d.comb += self.o.payload.count.eq(sent)
        with m.If(self.o.valid & self.o.ready):
            m.d.sync += sent.eq(sent + 1)
            with m.If(end):
                m.d.sync += sent.eq(0)
        return m
