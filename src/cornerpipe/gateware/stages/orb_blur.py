"""ORB's smoothing of the pixel stream, bit for bit: OpenCV's float32 ``GaussianBlur(img,
(7, 7), 2, 2)`` as :func:`cornerpipe.orb.blur` defines it, in integer arithmetic."""

from amaranth.hdl import Cat, Mux, Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ... import orb
from ..geometry import beats_behind, pixel_age
from ..layouts import PIXEL_BITS, beat_layout, beat_rest_layout
from ..pipeline import DATA, Stage, delayed
from .line_buffers import LineBuffers

__all__ = ["OrbBlur", "FRACTION_BITS", "TAPS", "ROUNDED_BITS"]

#: The float32 taps of orb.BLUR_KERNEL are all multiples of 2 ** -FRACTION_BITS: as integers
#: in those units (centre out), they make every product and sum of the blur an exact integer.
FRACTION_BITS = 27
TAPS = tuple(int(tap) for tap in orb.BLUR_KERNEL.astype(float) * 2 ** FRACTION_BITS)
assert all(tap / 2 ** FRACTION_BITS == float(kernel) for tap, kernel in
           zip(TAPS, orb.BLUR_KERNEL))
#: Significant bits of a float32.
ROUNDED_BITS = 24
#: The row sums (units 2 ** -FRACTION_BITS) are below 255 times the taps' sum, which is below
#: 1 (2 ** FRACTION_BITS); a pair of them and the column's sums (units 2 ** -2 FRACTION_BITS)
#: take what that leaves.
_ROW_BITS = PIXEL_BITS + FRACTION_BITS
_PAIR_BITS = _ROW_BITS + 1
_COLUMN_BITS = PIXEL_BITS + 2 * FRACTION_BITS
_RADIUS = orb.BLUR_RADIUS
#: The row pass's steps, left to right: the taps of the pixels dx = -3 .. 3.
_ROW_TAPS = TAPS[:0:-1] + TAPS
assert 255 * sum(_ROW_TAPS) < 2 ** _ROW_BITS


def _to_float32(m, value, width, name):
    """A register of ``value`` (an unsigned integer below 2 ** ``width``) rounded to
    ROUNDED_BITS significant bits, halves to even: float32's rounding of a non-negative
    number, whatever its scale. 1 cycle.

    The bits below the significant ones form a thermometer mask (bit j is dropped if the value
    reaches bit ROUNDED_BITS + j); its top bit is the rounding bit, the bits under it the
    sticky bits, and the bit above it the last kept one, where the rounding adds."""
    rounded = Signal(width, name=name, **DATA)
    dropped = width - ROUNDED_BITS
    if dropped <= 0:
        m.d.sync += rounded.eq(value)
        return rounded
    mask = Cat(*(value[ROUNDED_BITS + j:width].any() for j in range(dropped)))
    low = value[:dropped]
    half = (low & mask & ~(mask >> 1)).any()
    sticky = (low & (mask >> 1)).any()
    last_kept = Cat(mask, 0) & ~Cat(1, mask)        # the bit just above the mask
    odd = (value[:dropped + 1] & last_kept).any()
    truncated = Cat(low & ~mask, value[dropped:width])
    m.d.sync += rounded.eq(truncated + Mux(half & (sticky | odd), last_kept, 0))
    return rounded


def _multiply_add(m, product, addend, width, name):
    """float32(``product`` + ``addend``): their sum in one cycle, its rounding in the next."""
    total = Signal(width, name=f"{name}_sum", **DATA)
    m.d.sync += total.eq(product + addend)
    return _to_float32(m, total, width, name)


class OrbBlur(Stage):
    """Smooths each beat as ORB does (:func:`cornerpipe.orb.blur`), exactly.

    The output beat carries, with the input beat's threshold and tags, the smoothed pixels
    that are 3 lines and ``beats_behind(3, lanes)`` beats behind its own pixels, as the
    prefilter's do. OpenCV's float path is a row pass (seven fused multiply-adds from the
    left, each rounded to float32) and a column pass (the centre row times its tap, then for
    d = 1, 2, 3 the float32 sum of the rows d above and below times tap d, added and rounded),
    rounded to the nearest integer, halves to even. The taps are multiples of
    2 ** -FRACTION_BITS, so every value is an integer in those units (or their square's, in
    the column pass) and float32's rounding is a rounding to 24 significant bits
    (:func:`_to_float32`): the whole filter is exact integer arithmetic, and each step a
    register.

    The row pass comes first, on a shift register of pixels by age; the row sums then go into
    six line buffers of their own, whose columns make the column pass. Only pixels whose 7 x 7
    neighbourhood is inside the frame are ORB's (the others take pixels of neighbouring lines
    or frames, not the mirror): the descriptor unit reads no other, given an edge of at least
    ``orb.REACH + orb.BLUR_RADIUS``.

    Latency: 29 cycles (the shift register, the row pass's 15, the line buffers' 1, the
    column pass's 12); 30 with ``registered_rams``. Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    #: Cycles of the passes: the row pass's products and seven rounded sums; the column
    #: pass's pair sums, their products, four rounded sums and the final rounding.
    ROW_LATENCY = 1 + 2 * len(_ROW_TAPS)
    COLUMN_LATENCY = 2 + 1 + 2 * (_RADIUS + 1) + 1

    @staticmethod
    def _line_buffers(*, max_width, lanes, registered_rams, ecp5_block_rams):
        return dict(count=2 * _RADIUS, depth=max_width // lanes,
                    rest_shape=beat_rest_layout(lanes), registered=registered_rams,
                    ecp5=ecp5_block_rams)

    @staticmethod
    def latency_for(*, max_width, lanes=1, registered_rams=False, ecp5_block_rams=False):
        return 1 + OrbBlur.ROW_LATENCY + LineBuffers.latency_for(**OrbBlur._line_buffers(
            max_width=max_width, lanes=lanes, registered_rams=registered_rams,
            ecp5_block_rams=ecp5_block_rams)) + OrbBlur.COLUMN_LATENCY

    def __init__(self, *, max_width, lanes=1, registered_rams=False, ecp5_block_rams=False):
        self.max_width, self.lanes = max_width, lanes
        self.registered_rams, self.ecp5_block_rams = registered_rams, ecp5_block_rams
        super().__init__({
            "i": In(stream.Signature(beat_layout(lanes))),
            "o": Out(stream.Signature(beat_layout(lanes))),
        }, max_width=max_width, lanes=lanes, registered_rams=registered_rams,
            ecp5_block_rams=ecp5_block_rams)

    def logic(self, m):
        lanes = self.lanes
        lag_beats = beats_behind(_RADIUS, lanes)
        beat = self.i.payload

        # pixels[age]: the pixel ``age`` behind the newest, as the window's taps.
        oldest = pixel_age(lanes, lag_beats, 0, -_RADIUS)
        pixels = [Signal(PIXEL_BITS, name=f"pixel_p{age}", **DATA) for age in range(oldest + 1)]
        with m.If(self.i.valid):
            m.d.sync += [each.eq(beat.pixels[lanes - 1 - age] if age < lanes
                                 else pixels[age - lanes]) for age, each in enumerate(pixels)]
        valid = delayed(m, self.i.valid, 1, "shifted_valid")
        rest = Signal(beat_rest_layout(lanes))
        m.d.sync += rest.eq(Cat(beat.threshold, beat.tags))

        rows = Signal(data.ArrayLayout(_ROW_BITS, lanes))
        for lane in range(lanes):
            m.d.comb += rows[lane].eq(self._row_pass(m, lane, [
                pixels[pixel_age(lanes, lag_beats, lane, dx)]
                for dx in range(-_RADIUS, _RADIUS + 1)]))

        m.submodules.line_buffers = lines = self.enclose(LineBuffers(
            data.ArrayLayout(_ROW_BITS, lanes), **self._line_buffers(
                max_width=self.max_width, lanes=lanes, registered_rams=self.registered_rams,
                ecp5_block_rams=self.ecp5_block_rams)))
        rest = delayed(m, rest, self.ROW_LATENCY, "row_rest")
        m.d.comb += [
            lines.i.valid.eq(delayed(m, valid, self.ROW_LATENCY, "row_valid")),
            lines.i.payload.value.eq(rows),
            lines.i.payload.line_end.eq(rest.tags[0].line_end),
            lines.i.payload.rest.eq(rest),
            lines.o.ready.eq(self.o.ready),
        ]
        column = lines.o.payload.column
        for lane in range(lanes):
            m.d.comb += self.o.payload.pixels[lane].eq(self._column_pass(
                m, lane, [column[line][lane] for line in range(2 * _RADIUS + 1)]))
        rest = delayed(m, lines.o.payload.rest, self.COLUMN_LATENCY, "column_rest")
        m.d.comb += [
            self.o.valid.eq(delayed(m, lines.o.valid, self.COLUMN_LATENCY, "column_valid")),
            self.o.payload.threshold.eq(rest.threshold),
            self.o.payload.tags.eq(rest.tags),
        ]

    def _row_pass(self, m, lane, pixels):
        """The row sum of the pixels dx = -3 .. 3 of a lane: step k's product is formed two
        cycles after step k - 1's, from its pixel delayed that long, in the cycle that step's
        rounded sum is made (ROW_LATENCY cycles)."""
        total = 0
        for step, (pixel, tap) in enumerate(zip(pixels, _ROW_TAPS)):
            pixel = delayed(m, pixel, 2 * step, f"row_{lane}_pixel{step}", **DATA)
            product = delayed(m, pixel * tap, 1, f"row_{lane}_product{step}", **DATA)
            total = _multiply_add(m, product, total, _ROW_BITS, f"row_{lane}_step{step}")
        return total

    def _column_pass(self, m, lane, rows):
        """The smoothed pixel of a column of seven row sums (newest line first):
        COLUMN_LATENCY cycles."""
        centre = rows[_RADIUS]
        pairs = [_multiply_add(m, rows[_RADIUS - d], rows[_RADIUS + d], _PAIR_BITS,
                               f"column_{lane}_pair{d}") for d in range(1, _RADIUS + 1)]
        # Step d's product is made in the cycle before its sum: centre's at cycle 3, after
        # the pairs' rounding; then every two cycles.
        total = 0
        for d, value in enumerate([delayed(m, centre, 2, f"column_{lane}_centre", **DATA),
                                   *pairs]):
            value = delayed(m, value, 2 * d, f"column_{lane}_factor{d}", **DATA)
            product = delayed(m, value * TAPS[d], 1, f"column_{lane}_product{d}", **DATA)
            total = _multiply_add(m, product, total, _COLUMN_BITS, f"column_{lane}_step{d}")
        # To the nearest integer, halves to even, at most 255.
        whole, fraction = total[2 * FRACTION_BITS:], total[:2 * FRACTION_BITS]
        half = 1 << (2 * FRACTION_BITS - 1)
        up = (fraction > half) | ((fraction == half) & whole[0])
        rounded = Signal(PIXEL_BITS + 1)
        m.d.comb += rounded.eq(whole + up)
        smoothed = Signal(PIXEL_BITS, name=f"smoothed_{lane}", **DATA)
        m.d.sync += smoothed.eq(Mux(rounded > 255, 255, rounded))
        return smoothed
