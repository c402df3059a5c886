"""The prefilter: a binomial blur of the pixel stream before the window (docs/spec.md,
"Prefilter"), with line buffers of its own."""

from amaranth.hdl import Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ... import spec
from ..geometry import beats_behind, pixel_age
from ..layouts import PIXEL_BITS, beat_layout, beat_rest_layout
from ..pipeline import DATA, Stage, times
from .line_buffers import LineBuffers

__all__ = ["Prefilter"]


def _line_buffers(*, name, max_width, lanes, registered_rams, ecp5_block_rams):
    """The keywords of the prefilter's line buffers (and so of their latency)."""
    return dict(count=len(spec.PREFILTERS[name]) - 1, depth=max_width // lanes,
                rest_shape=beat_rest_layout(lanes), registered=registered_rams,
                ecp5=ecp5_block_rams)


class Prefilter(Stage):
    """Blurs each beat with the prefilter ``name`` of :data:`cornerpipe.spec.PREFILTERS`.

    The output beat carries, with the input beat's threshold and tags, the filtered pixels
    that are r = ``prefilter_radius(name)`` lines and ``beats_behind(r, lanes)`` beats behind
    its own pixels, the newest whose k x k neighbourhood has arrived. Each column of k lines
    from the line buffers is summed with the taps (the column pass), the column sums go
    through a shift register of pixel ages as the window's pixels do, and the row pass sums
    them and rounds as the spec does. Near the frame's edges the sums take pixels of
    neighbouring lines or of other frames: FrameSync's ``interior`` tag, grown by r, keeps
    every window that reads such a pixel from being a corner.

    Latency: 3 cycles (line buffers, column sums into the shift register, row sum); 4 with
    ``registered_rams``. Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    @staticmethod
    def latency_for(*, name, max_width, lanes=1, registered_rams=False, ecp5_block_rams=False):
        return LineBuffers.latency_for(**_line_buffers(
            name=name, max_width=max_width, lanes=lanes, registered_rams=registered_rams,
            ecp5_block_rams=ecp5_block_rams)) + 2

    def __init__(self, *, name, max_width, lanes=1, registered_rams=False,
                 ecp5_block_rams=False):
        if name not in spec.PREFILTERS:
            raise ValueError(f"name must be one of {', '.join(spec.PREFILTERS)}, not {name!r}")
        self.name = name
        self.max_width = max_width
        self.lanes = lanes
        self.registered_rams = registered_rams
        self.ecp5_block_rams = ecp5_block_rams
        super().__init__({
            "i": In(stream.Signature(beat_layout(lanes))),
            "o": Out(stream.Signature(beat_layout(lanes))),
        }, name=name, max_width=max_width, lanes=lanes, registered_rams=registered_rams,
            ecp5_block_rams=ecp5_block_rams)

    def logic(self, m):
        lanes, taps = self.lanes, spec.PREFILTERS[self.name]
        r, shift = spec.prefilter_radius(self.name), spec.prefilter_shift(self.name)
        m.submodules.line_buffers = lines = self.enclose(LineBuffers(
            data.ArrayLayout(PIXEL_BITS, lanes), **_line_buffers(
                name=self.name, max_width=self.max_width, lanes=lanes,
                registered_rams=self.registered_rams, ecp5_block_rams=self.ecp5_block_rams)))
        m.d.comb += lines.fed_by(self.i, self.o.ready)
        column = lines.o.payload.column
        # The column pass, per lane of the column just read: at most 255 x 2 ** (k - 1).
        column_sum_bits = PIXEL_BITS + len(taps) - 1
        column_sums = [sum(times(column[line][lane], tap) for line, tap in enumerate(taps))
                       for lane in range(lanes)]

        # sums[age]: the column sum ``age`` pixels behind the newest, as the window's taps.
        lag_beats = beats_behind(r, lanes)
        oldest = pixel_age(lanes, lag_beats, 0, -r)
        sums = [Signal(column_sum_bits, name=f"column_sum_p{age}", **DATA)
                for age in range(oldest + 1)]
        with m.If(lines.o.valid):
            m.d.sync += [each.eq(column_sums[lanes - 1 - age] if age < lanes
                                 else sums[age - lanes]) for age, each in enumerate(sums)]
        valid = Signal()
        rest = Signal.like(lines.o.payload.rest)
        m.d.sync += [valid.eq(lines.o.valid), rest.eq(lines.o.payload.rest)]

        # The row pass and the rounding: (S + 2 ** (shift - 1)) >> shift.
        filtered = Signal(data.ArrayLayout(PIXEL_BITS, lanes), **DATA)
        for lane in range(lanes):
            total = sum(times(sums[pixel_age(lanes, lag_beats, lane, dx)], tap)
                        for dx, tap in zip(range(-r, r + 1), taps))
            m.d.sync += filtered[lane].eq((total + (1 << (shift - 1))) >> shift)
        m.d.comb += self.o.payload.pixels.eq(filtered)
        m.d.sync += [
            self.o.valid.eq(valid),
            self.o.payload.threshold.eq(rest.threshold),
            self.o.payload.tags.eq(rest.tags),
        ]
