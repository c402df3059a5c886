"""The thresholder: 16 bright and 16 dark comparisons against the centre (Kraft 2008)."""

from amaranth.hdl import Cat, Mux, Signal, signed
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ..layouts import (
    BOUND_COPIES,
    CIRCLE_SIZE,
    PIXEL_BITS,
    bound_copy,
    terms_layout,
    window_layout,
)
from ..pipeline import DATA, Stage, delayed

__all__ = ["Thresholder"]


class Thresholder(Stage):
    """For each circle pixel: its margin, ``I_x - I_p - t`` if it is bright and
    ``I_p - I_x - t`` if it is dark; and the bright and dark flags (the paper's 16 + 16 bits).

    The margins masked by the flags (:func:`~.layouts.term`) are exactly the terms of the
    ``sad`` score, and what the ``max-threshold`` score's minima are taken over; the flags
    feed the contiguity test. ``I_p + t`` and ``I_p - t`` come ready-made from the window.

    ``route_registers`` (:meth:`ProcessorConfig.route_registers
    <cornerpipe.gateware.ProcessorConfig.route_registers>`): the subtractions take a cycle of
    their own, on the bounds as they are. Without, the stage is one cycle, on the bounds
    :func:`~.layouts.complemented`, as the window presents them then.

    Latency: 2 cycles with ``route_registers``, else 1. Stall rule: the
    :class:`~..pipeline.Stage`'s.
    """

    def __init__(self, *, route_registers=True):
        self.route_registers = route_registers
        super().__init__({"i": In(stream.Signature(window_layout)),
                          "o": Out(stream.Signature(terms_layout))},
                         route_registers=route_registers)

    @staticmethod
    def latency_for(*, route_registers=True):
        return 2 if route_registers else 1

    def logic(self, m):
        beat = self.i.payload
        differences = self._subtractions(m) if self.route_registers else None
        before = self.latency - 1     # the cycles before those of the flags and margins
        m.d.sync += [
            self.o.valid.eq(delayed(m, self.i.valid, before, "valid")),
            self.o.payload.threshold.eq(delayed(m, beat.threshold, before, "threshold", **DATA)),
            self.o.payload.tags.eq(delayed(m, beat.tags, before, "tags")),
        ]
        # The margins and flags, registers without a reset (pipeline.DATA) behind the port.
        margin = Signal.like(self.o.payload.margin, **DATA)
        bright = Signal.like(self.o.payload.bright, **DATA)
        dark = Signal.like(self.o.payload.dark, **DATA)
        m.d.comb += [self.o.payload.margin.eq(margin), self.o.payload.bright.eq(bright),
                     self.o.payload.dark.eq(dark)]
        if self.route_registers:
            self._from_differences(m, differences, margin, bright, dark)
        else:
            self._in_one_cycle(m, margin, bright, dark)

    def _in_one_cycle(self, m, margin, bright, dark):
        """The flags and margins from additions on the complemented bounds: a pixel x with
        the low bytes U and L of the bounds is bright where x + ~U + 1 = x - U + 256 is above
        256, dark where x + ~L = x - L + 255 is below 255, and the margins are x - U and
        L - x, the first sum's low byte and the second's complemented."""
        beat = self.i.payload
        for index in range(CIRCLE_SIZE):
            pixel = beat.circle[index]
            upper, lower = beat.upper[bound_copy(index)], beat.lower[bound_copy(index)]
            # The top bits are the bounds' own: set where no pixel is of that polarity.
            no_bright, no_dark = upper[PIXEL_BITS], lower[PIXEL_BITS]
            above = Signal(PIXEL_BITS + 1, name=f"above_{index}")    # x - U + 256
            below = Signal(PIXEL_BITS + 1, name=f"below_{index}")    # x - L + 255
            m.d.comb += [above.eq(pixel + upper[:PIXEL_BITS] + 1),
                         below.eq(pixel + lower[:PIXEL_BITS])]
            at_least_upper = above[PIXEL_BITS]
            m.d.sync += [
                margin[index].eq(Mux(~at_least_upper | no_bright, ~below[:PIXEL_BITS],
                                     above[:PIXEL_BITS])),
                bright[index].eq(~no_bright & at_least_upper & above[:PIXEL_BITS].any()),
                dark[index].eq(~no_dark & ~below[PIXEL_BITS] & ~below[:PIXEL_BITS].all()),
            ]

    def _subtractions(self, m):
        """The first of two cycles: the subtractions, and the bounds' top bits, registered
        (``differences``, ``no_bright``, ``no_dark``). In one cycle, the subtractor and the
        tests behind it were five levels of logic fed by the window's taps, each of which
        reaches several lanes' circles: the critical path at 8 lanes on the ECP5 (5.3 ns,
        187.7 MHz)."""
        beat = self.i.payload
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
                differences[index].above.eq(pixel - beat.upper[bound_copy(index)][:PIXEL_BITS]),
                differences[index].below.eq(beat.lower[bound_copy(index)][:PIXEL_BITS] - pixel),
            ]
        return differences, no_bright, no_dark

    @staticmethod
    def _from_differences(m, subtracted, margin, bright, dark):
        """The second of two cycles: the flags and margins from the differences."""
        differences, no_bright, no_dark = subtracted
        for index in range(CIRCLE_SIZE):
            above, below = differences[index].above, differences[index].below
            no_bright_here, no_dark_here = no_bright[bound_copy(index)], no_dark[bound_copy(index)]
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
