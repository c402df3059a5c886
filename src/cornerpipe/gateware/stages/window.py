"""The 7 x 7 window: six line buffers and seven shift registers (Kraft 2008 fig. 2)."""

from amaranth.hdl import Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ...spec import CIRCLE, RADIUS
from ..geometry import beats_behind, pixel_age
from ..layouts import (
    BOUND_COPIES,
    PIXEL_BITS,
    beat_layout,
    beat_rest_layout,
    complemented,
    window_layout,
)
from ..pipeline import Stage
from .line_buffers import LineBuffers

__all__ = ["Window"]

SIZE = 2 * RADIUS + 1


def _line_buffers(*, max_width, lanes, registered_rams, ecp5_block_rams):
    """The keywords of the window's line buffers (and so of their latency)."""
    return dict(count=SIZE - 1, depth=max_width // lanes, rest_shape=beat_rest_layout(lanes),
                registered=registered_rams, ecp5=ecp5_block_rams)


class Window(Stage):
    """Presents, for each lane of a beat, the 16 circle pixels and the centre of its window.
    The centres are ``RADIUS`` lines and ``beats_behind(RADIUS, lanes)`` beats behind the
    newest beat, so that the pixels right of every centre have arrived.

    Each line of the window is a shift register of pixels that moves ``lanes`` pixels per
    beat; only the positions the circles and the centres need (and those that feed them) are
    registers: for one lane, 43 of the 49. The window also presents ``upper`` = I_p + t and
    ``lower`` = I_p - t for the thresholder: with ``route_registers``
    (:meth:`ProcessorConfig.route_registers
    <cornerpipe.gateware.ProcessorConfig.route_registers>`) as they are, in a copy for
    each half of the circle; without, :func:`~..layouts.complemented`, in one copy, as the
    thresholder of one cycle takes them.

    Latency: 2 cycles (line buffers, shift registers); 3 with ``registered_rams`` (see
    :class:`LineBuffers`). Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    @staticmethod
    def latency_for(*, max_width, lanes=1, registered_rams=False, ecp5_block_rams=False,
                    route_registers=True):
        return LineBuffers.latency_for(**_line_buffers(
            max_width=max_width, lanes=lanes, registered_rams=registered_rams,
            ecp5_block_rams=ecp5_block_rams)) + 1

    def __init__(self, *, max_width, lanes=1, registered_rams=False, ecp5_block_rams=False,
                 route_registers=True):
        self.max_width = max_width
        self.route_registers = route_registers
        self.lanes = lanes
        self.registered_rams = registered_rams
        self.ecp5_block_rams = ecp5_block_rams
        super().__init__({
            "i": In(stream.Signature(beat_layout(lanes))),
            "o": Out(stream.Signature(data.ArrayLayout(window_layout, lanes))),
        }, max_width=max_width, lanes=lanes, registered_rams=registered_rams,
            ecp5_block_rams=ecp5_block_rams, route_registers=route_registers)

    def logic(self, m):
        lanes = self.lanes
        m.submodules.line_buffers = lines = self.enclose(LineBuffers(
            data.ArrayLayout(PIXEL_BITS, lanes), **_line_buffers(
                max_width=self.max_width, lanes=lanes, registered_rams=self.registered_rams,
                ecp5_block_rams=self.ecp5_block_rams)))
        m.d.comb += lines.fed_by(self.i, self.o.ready)
        column = lines.o.payload.column
        lag_beats = beats_behind(RADIUS, lanes)

        # taps[(line, age)]: the pixel ``line`` lines and ``age`` pixels behind the newest.
        # A tap loads from the tap ``lanes`` pixels younger, or from the column just read.
        def source(line, age):
            return column[line][lanes - 1 - age] if age < lanes else taps[line, age - lanes]

        oldest_age = {}
        for lane in range(lanes):
            for dx, dy in CIRCLE + ((0, 0),):
                line, age = RADIUS - dy, pixel_age(lanes, lag_beats, lane, dx)
                oldest_age[line] = max(oldest_age.get(line, 0), age)
        taps = {}
        for line, oldest in oldest_age.items():
            for age in range(oldest + 1):
                # Without a reset, as no pixel needs one: a reset would take a gate in front
                # of the enable (on iCE40 a flip-flop's reset acts only while it is enabled).
                taps[line, age] = Signal(PIXEL_BITS, name=f"tap_l{line}_p{age}",
                                         reset_less=True)
        with m.If(lines.o.valid):
            m.d.sync += [tap.eq(source(*key)) for key, tap in taps.items()]

        threshold = lines.o.payload.rest.threshold
        for lane in range(lanes):
            window = self.o.payload[lane]
            centre_age = pixel_age(lanes, lag_beats, lane, 0)
            # I_p + t and I_p - t are formed from the pixel that moves into the centre with
            # this shift, in the same cycle: the thresholder then starts from registers
            # instead of waiting for an adder whose output fans out to 32 comparisons.
            # With the route registers they go to 32 subtractors each, too many for one
            # register on iCE40's routing at several lanes, so each has two copies. Yosys
            # merges registers that load the same value under the same enable, so the second
            # loads on every advance, valid beat or bubble: on a bubble it takes a value
            # nothing uses (the bubble's own window), and the next valid beat loads it again.
            next_centre = source(RADIUS, centre_age)
            assert BOUND_COPIES == 2
            copies = BOUND_COPIES if self.route_registers else 1
            for copy in range(copies):
                upper = Signal.like(window.upper[copy], name=f"upper_{lane}_{copy}",
                                    reset_less=True)
                lower = Signal.like(window.lower[copy], name=f"lower_{lane}_{copy}",
                                    reset_less=True)
                if self.route_registers:
                    bounds = [upper.eq(next_centre + threshold),
                              lower.eq(next_centre - threshold)]
                else:
                    bounds = [upper.eq(complemented(next_centre + threshold)),
                              lower.eq(complemented(next_centre - threshold))]
                if copy == 0:
                    with m.If(lines.o.valid):
                        m.d.sync += bounds
                else:
                    m.d.sync += bounds
                for served in range(copy, BOUND_COPIES, copies):
                    m.d.comb += [window.upper[served].eq(upper),
                                 window.lower[served].eq(lower)]
            m.d.sync += [
                window.threshold.eq(threshold),
                window.tags.eq(lines.o.payload.rest.tags[lane]),
            ]
            m.d.comb += window.centre.eq(taps[RADIUS, centre_age])
            for index, (dx, dy) in enumerate(CIRCLE):
                m.d.comb += window.circle[index].eq(
                    taps[RADIUS - dy, pixel_age(lanes, lag_beats, lane, dx)])
        m.d.sync += self.o.valid.eq(lines.o.valid)
