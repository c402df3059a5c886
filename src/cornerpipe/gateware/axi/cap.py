"""The per-frame cap on the keypoint list."""

from amaranth.hdl import Module, Shape, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["KeypointCap"]


class KeypointCap(wiring.Component):
    """Passes at most ``last + 1`` keypoints of each frame (the first ones, in raster order)
    from ``i`` to ``o`` and drops the rest, then the frame's end beat, its ``count`` replaced
    by the number of keypoints sent.

    ``last`` is the count of the frame's last keypoint to pass: the cap less one, all ones
    for no cap (no keypoint's count reaches it: a frame holds fewer keypoints than that). It
    must be the frame's own while any of the frame's beats is at the input (the IP queues
    MAX_KEYPOINTS - 1 from each SOF until the frame's end beat has left). ``dropped`` is 1
    in each cycle a keypoint is dropped. A dropped beat is taken whatever ``o.ready`` says,
    so the cap never holds the processor back.

    The cap counts nothing itself: a keypoint beat's ``count`` (the keypoints before it in
    its frame, as the keypoint list sends it) says where it stands, and the keypoints sent are
    the first ones, so after a keypoint has passed, ``count + 1`` of them have been sent (the
    keypoint list's own ``count + 1``, which synthesis shares once the design is flattened).
    Whether a beat passes is decided by a register (the frame has dropped since the keypoint
    whose count is ``last``), set by an equality of two registers, the count and ``last``:
    no adder or comparison sits between the processor's stream and the output's handshake,
    nor before the register.

    Latency: none, ``o`` is ``i`` gated; ``i.ready`` depends on ``o.ready``.
    """

    def __init__(self, layout):
        super().__init__({
            "i": In(stream.Signature(layout)),
            "o": Out(stream.Signature(layout)),
            "last": In(Shape.cast(layout["count"].shape).width),
            "dropped": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        sent = Signal.like(self.i.payload.count)   # keypoints of the frame sent so far
        # The frame has sent its cap: the beats before its end beat are dropped. One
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
                m.d.sync += [sent.eq(0), dropping.eq(0)]
            with m.Else():
                m.d.sync += [sent.eq(self.i.payload.count + 1),
                             dropping.eq(self.i.payload.count == self.last)]
        return m
