"""The per-frame cap on the keypoint list."""

from amaranth.hdl import Module, Shape, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["KeypointCap"]


class KeypointCap(wiring.Component):
    """Passes at most ``limit`` keypoints of each frame (the first ones, in raster order; 0 =
    no cap) from ``i`` to ``o`` and drops the rest, then the frame's end beat, its ``count``
    replaced by the number of keypoints sent.

    ``limit`` must be the frame's own while any of its beats is at the input (the IP queues
    each frame's limit from its SOF until its end beat has left). ``dropped`` is 1 in each
    cycle a keypoint is dropped. A dropped beat is taken whatever ``o.ready`` says, so the cap
    never holds the processor back.

    The cap counts nothing itself: a keypoint beat's ``count`` (the keypoints before it in
    its frame, as the keypoint list sends it) says where it stands, and the keypoints sent are
    the first ones, so after a keypoint has passed, ``count + 1`` of them have been sent (the
    keypoint list's own ``count + 1``, which synthesis shares once the design is flattened).
    Whether a beat passes is decided by registers alone (the frame's first keypoint always
    passes, later ones until the count sent reaches the limit, which a limit of 0 never is),
    so no comparison of counts sits between the processor's stream and the output's
    handshake.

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
        sent = Signal.like(self.i.payload.count)   # keypoints of the frame sent so far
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
                m.d.sync += [sent.eq(0), dropping.eq(0)]
            with m.Else():
                sent_after = self.i.payload.count + 1
                m.d.sync += [sent.eq(sent_after), dropping.eq(sent_after == self.limit)]
        return m
