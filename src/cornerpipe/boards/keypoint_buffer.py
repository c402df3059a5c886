"""The keypoint buffer between the processor and the reply: the processor is never stalled by
the link, so what the link cannot take yet waits here, and what finds no room is counted."""

from amaranth.hdl import Cat, Module, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.wiring import In, Out

from ..gateware.layouts import keypoint_layout
from ..spec import check_integer

__all__ = ["KeypointBuffer", "buffered_layout", "MIN_DEPTH", "DEPTH_LIMIT"]

#: The keypoint FIFO's depth: at least 2 entries, and below 2**16 (the info block's field).
MIN_DEPTH, DEPTH_LIMIT = 2, 1 << 16


def buffered_layout(config):
    """A beat out of the buffer for the processor ``config``: a keypoint (``x``, ``y``,
    ``score``), or with ``end`` set, the frame's end, with ``count`` (the keypoints the
    processor found) and ``dropped`` (those that found the FIFO full); ``count`` and
    ``dropped`` mean nothing on a keypoint's beat, nor ``x``, ``y`` and ``score`` on the end's."""
    listing = keypoint_layout(config.options.score, max_width=config.max_width,
                              max_height=config.max_height)
    return data.StructLayout({**{name: listing[name].shape for name in ("x", "y", "score")},
                              "end": 1, "count": 32, "dropped": 32})


class KeypointBuffer(wiring.Component):
    """The processor's keypoint list in on ``i``, a FIFO of ``fifo_depth`` keypoints out on
    ``o``, then one end beat once the processor's end beat has come and the FIFO is empty.

    Stall rule: ``i`` is always ready; a keypoint that finds the FIFO full is dropped and
    counted in the end beat's ``dropped``. Taking the end beat clears the counts for the next
    frame. Latency: a keypoint is on ``o`` two cycles after it is taken (the FIFO's output
    register), the end beat a cycle after the last keypoint has left.
    """

    def __init__(self, config, *, fifo_depth):
        fifo_depth = check_integer("fifo_depth", fifo_depth, least=MIN_DEPTH)
        if fifo_depth >= DEPTH_LIMIT:
            raise ValueError(f"fifo_depth must be below {DEPTH_LIMIT}, not {fifo_depth}")
        self.config, self.fifo_depth = config, fifo_depth
        super().__init__({
            "i": In(stream.Signature(keypoint_layout(
                config.options.score, max_width=config.max_width,
                max_height=config.max_height))),
            "o": Out(stream.Signature(buffered_layout(config))),
        })

    def elaborate(self, platform):
        m = Module()
        stored = data.StructLayout({name: self.o.payload.shape()[name].shape
                                    for name in ("x", "y", "score")})
        m.submodules.fifo = fifo = SyncFIFOBuffered(width=stored.size, depth=self.fifo_depth)
        keypoint = self.i.payload
        ended = Signal()
        count, dropped = Signal(32), Signal(32)
        m.d.comb += [self.i.ready.eq(1),
                     fifo.w_data.eq(Cat(keypoint.x, keypoint.y, keypoint.score)),
                     fifo.w_en.eq(self.i.valid & ~keypoint.end)]
        with m.If(self.i.valid):
            with m.If(keypoint.end):
                m.d.sync += [ended.eq(1), count.eq(keypoint.count)]
            with m.Elif(~fifo.w_rdy):
                m.d.sync += dropped.eq(dropped + 1)

        # The end follows the last keypoint, so once it has come the FIFO holds them all;
        # its level counts the one on its way to the output register too.
        head = data.View(stored, fifo.r_data)
        last = ended & (fifo.level == 0)
        m.d.comb += [self.o.valid.eq(fifo.r_rdy | last), self.o.payload.end.eq(~fifo.r_rdy),
                     self.o.payload.x.eq(head.x), self.o.payload.y.eq(head.y),
                     self.o.payload.score.eq(head.score), self.o.payload.count.eq(count),
                     self.o.payload.dropped.eq(dropped), fifo.r_en.eq(self.o.ready)]
        with m.If(last & self.o.ready):
            m.d.sync += [ended.eq(0), count.eq(0), dropped.eq(0)]
        return m
