"""The thresholder: 16 bright and 16 dark comparisons against the centre (Kraft 2008)."""

from amaranth.hdl import Cat, Mux, Signal, signed
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ..layouts import BOUND_COPIES, CIRCLE_SIZE, PIXEL_BITS, terms_layout, window_layout
from ..pipeline import DATA, Stage, delayed

__all__ = ["Thresholder"]


class Thresholder(Stage):
    """For each circle pixel: its margin, ``I_x - I_p - t`` if it is bright and
    ``I_p - I_x - t`` if it is dark; and the bright and dark flags (the paper's 16 + 16 bits).

    The margins masked by the flags (:func:`~.layouts.term`) are exactly the terms of the
    ``sad`` score, and what the ``max-threshold`` score's minima are taken over; the flags
    feed the contiguity test. ``I_p + t`` and ``I_p - t`` come ready-made from the window.

    Latency: 2 cycles. Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    def __init__(self):
        super().__init__({"i": In(stream.Signature(window_layout)),
                          "o": Out(stream.Signature(terms_layout))})

    @staticmethod
    def latency_for():
        return 2

    def logic(self, m):
        beat = self.i.payload
        share = CIRCLE_SIZE // BOUND_COPIES   # circle pixels per copy of the bounds
        # Two cycles: the subtractions, then the flags and margins from their results. In one,
        # the subtractor and the tests behind it were five levels of logic fed by the window's
        # taps, each of which reaches several lanes' circles: the critical path at 8 lanes on
        # the ECP5 (5.3 ns, 187.7 MHz).
        differences = Signal(data.ArrayLayout(data.StructLayout({
            "above": signed(PIXEL_BITS + 1), "below": signed(PIXEL_BITS + 1)}), CIRCLE_SIZE),
            **DATA)
        no_bright = Signal(BOUND_COPIES, **DATA)
        no_dark = Signal(BOUND_COPIES, **DATA)
        m.d.sync += [
            no_bright.eq(Cat(upper[PIXEL_BITS] for upper in beat.upper)),
            no_dark.eq(Cat(lower[PIXEL_BITS] for lower in beat.lower)),
        ]
        # A bound outside 0..255 (upper >= 256, lower < 0) makes no pixel of its polarity,
        # which its top bit says; so one 8-bit subtractor per polarity, on the bounds' low
        # bytes, is all the comparison needs.
        for index in range(CIRCLE_SIZE):
            pixel = beat.circle[index]
            m.d.sync += [
                differences[index].above.eq(pixel - beat.upper[index // share][:PIXEL_BITS]),
                differences[index].below.eq(beat.lower[index // share][:PIXEL_BITS] - pixel),
            ]
        m.d.sync += [
            self.o.valid.eq(delayed(m, self.i.valid, 1, "valid")),
            self.o.payload.threshold.eq(delayed(m, beat.threshold, 1, "threshold", **DATA)),
            self.o.payload.tags.eq(delayed(m, beat.tags, 1, "tags")),
        ]
        # The margins and flags, registers without a reset (pipeline.DATA) behind the port.
        margin = Signal.like(self.o.payload.margin, **DATA)
        bright = Signal.like(self.o.payload.bright, **DATA)
        dark = Signal.like(self.o.payload.dark, **DATA)
        m.d.comb += [self.o.payload.margin.eq(margin), self.o.payload.bright.eq(bright),
                     self.o.payload.dark.eq(dark)]
        for index in range(CIRCLE_SIZE):
            above, below = differences[index].above, differences[index].below
            no_bright_here, no_dark_here = no_bright[index // share], no_dark[index // share]
            # A pixel is bright where its difference above the upper bound is positive (not
            # negative, and not 0: the 8 bits of an equal pixel's difference are 0), dark
            # where the one below the lower bound is; the margin is whichever is not negative.
            m.d.sync += [
                # A dark pixel lies below the upper bound, or no pixel is bright.
                margin[index].eq(
                    Mux(above[-1] | no_bright_here, below[:PIXEL_BITS], above[:PIXEL_BITS])),
                bright[index].eq(
                    ~no_bright_here & ~above[-1] & above[:PIXEL_BITS].any()),
                dark[index].eq(
                    ~no_dark_here & ~below[-1] & below[:PIXEL_BITS].any()),
            ]
