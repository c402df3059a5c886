"""The thresholder: 16 bright and 16 dark comparisons against the centre (Kraft 2008)."""

from amaranth.hdl import Mux
from amaranth.lib import stream
from amaranth.lib.wiring import In, Out

from ..layouts import BOUND_COPIES, CIRCLE_SIZE, PIXEL_BITS, terms_layout, window_layout
from ..pipeline import Stage

__all__ = ["Thresholder"]


class Thresholder(Stage):
    """For each circle pixel: its margin, ``I_x - I_p - t`` if it is bright and
    ``I_p - I_x - t`` if it is dark; and the bright and dark flags (the paper's 16 + 16 bits).

    The margins masked by the flags (:func:`~.layouts.term`) are exactly the terms of the
    ``sad`` score, and what the ``max-threshold`` score's minima are taken over; the flags
    feed the contiguity test. ``I_p + t`` and ``I_p - t`` come ready-made from the window.

    Latency: 1 cycle. Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    def __init__(self):
        super().__init__({"i": In(stream.Signature(window_layout)),
                          "o": Out(stream.Signature(terms_layout))})

    @staticmethod
    def latency_for():
        return 1

    def logic(self, m):
        beat = self.i.payload
        share = CIRCLE_SIZE // BOUND_COPIES   # circle pixels per copy of the bounds
        m.d.sync += [
            self.o.valid.eq(self.i.valid),
            self.o.payload.threshold.eq(beat.threshold),
            self.o.payload.tags.eq(beat.tags),
        ]
        for index in range(CIRCLE_SIZE):
            pixel = beat.circle[index]
            upper = beat.upper[index // share]     # I_p + t, from the window
            lower = beat.lower[index // share]     # I_p - t
            # One 8-bit subtractor per polarity, on the bounds' low bytes: a bound outside
            # 0..255 (upper >= 256, lower < 0) makes no pixel of its polarity, which its top
            # bit, a register, says beside the subtractor. A pixel is bright where its
            # difference above the upper bound is positive, dark where the one below the
            # lower bound is, and the margin is whichever is not negative: that waits for a
            # sign bit only. A flag also needs its difference to be non-zero: that is tested
            # on the operands, beside the subtractor, so that it too waits for the sign only.
            no_bright, no_dark = upper[PIXEL_BITS], lower[PIXEL_BITS]
            above = pixel - upper[:PIXEL_BITS]     # > 0: bright, and the margin
            below = lower[:PIXEL_BITS] - pixel     # > 0: dark, and the margin
            above_sign, below_sign = above[-1], below[-1]
            m.d.sync += [
                # A dark pixel lies below the upper bound, or no pixel is bright.
                self.o.payload.margin[index].eq(
                    Mux(above_sign | no_bright, below[:PIXEL_BITS], above[:PIXEL_BITS])),
                self.o.payload.is_bright[index].eq(
                    ~no_bright & ~above_sign & (pixel != upper[:PIXEL_BITS])),
                self.o.payload.is_dark[index].eq(
                    ~no_dark & ~below_sign & (pixel != lower[:PIXEL_BITS])),
            ]
