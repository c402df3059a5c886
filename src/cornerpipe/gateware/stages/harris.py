"""The Harris sums of every pixel, beside the window: OpenCV's ORB ``HarrisResponses``."""

from amaranth.hdl import Module, Mux, Signal, signed
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ...harris import BLOCK_RADIUS, REACH
from ..geometry import pixel_age
from ..layouts import PIXEL_BITS, beat_layout, harris_layout
from ..pipeline import DATA, Stage, delayed, pipelined_tree
from .line_buffers import LineBuffers

__all__ = ["HarrisSums"]

#: What each beat takes into the line buffers beside its pixels: whether its line ends, and
#: whether its columns' centre row is row 3 (``top``) or row ``height - 4`` (``bottom``), where
#: a row one past the frame's edge is mirrored (see HarrisSums).
_REST = data.StructLayout({"line_end": 1, "top": 1, "bottom": 1})
#: The vertical parts of the derivatives of one pixel column, at each of the block's rows:
#: ``smooth`` = I(y-1) + 2 I(y) + I(y+1), ``slope`` = I(y+1) - I(y-1); and whether the column
#: is a line's first or last, where the derivative mirrors.
_ROWS = 2 * BLOCK_RADIUS + 1
_COLUMN = data.StructLayout({
    "smooth": data.ArrayLayout(PIXEL_BITS + 2, _ROWS),
    "slope": data.ArrayLayout(signed(PIXEL_BITS + 1), _ROWS),
    "first": 1, "last": 1,
})
#: Cycles of the sums themselves: the line buffers' read (a cycle more with registered_rams,
#: counted apart), the column parts' shift register, the derivatives, the products, the
#: column sums (3 levels), their shift register, the block sums (3 levels).
_OWN_LATENCY = 1 + 1 + 1 + 1 + 3 + 1 + 3


def _neighbours(before, centre, after, part, row):
    """The ``part`` of the columns left and right of ``centre`` at ``row``: in a line's first
    (last) column the column before (after) is the one after (before), the mirror."""
    left, right = getattr(before, part)[row], getattr(after, part)[row]
    return Mux(centre.first, right, left), Mux(centre.last, left, right)


def _line_buffers(*, lag, max_width, lanes, registered_rams, ecp5_block_rams):
    return dict(count=lag + REACH, depth=max_width // lanes, rest_shape=_REST,
                registered=registered_rams, ecp5=ecp5_block_rams)


class HarrisSums(Stage):
    """For each lane of each beat, the Harris sums a, b, c (:func:`cornerpipe.harris.sums`) of
    the beat's output pixel, the one ``lag`` lines and ``lag_beats`` beats behind the newest:
    it takes the beats the window takes and delivers the sums of a pixel with that pixel's
    beat out of the NMS (``latency``, the pipeline's, is a parameter), where the keypoint
    list picks them up.

    Its own line buffers hold ``lag + REACH`` lines of pixels, so that the 9 x 9 neighbourhood
    of the output pixel has arrived (``lag`` is at least 4: the NMS is 3 x 3 or 5 x 5). Each
    pixel column, as it arrives, is reduced to the vertical parts of both derivatives at the
    block's seven rows; two columns later the derivatives of the column between follow, then
    their products, summed down the column; the block sums add seven of those column sums.
    That costs 21 multipliers per lane where a 9 x 9 window of pixels would take 147.

    The picture's edge is mirrored as OpenCV's ``BORDER_REFLECT_101`` on the derivatives: in
    a line's first (last) column the column before (after) is the one after (before); on the
    frame's first (last) row the row above (below) is the one below (above). Interior pixels
    need only the rows that are one past the edge, so a column's centre row on row 3 reads
    row 1 in place of row -1, and on row ``height - 4`` row ``height - 2`` in place of
    ``height``. The column's first and last flags come from the beats' ``line_end``; its rows
    are counted from the output position's ``sof`` tag, and compared with the frame's height,
    which ``start`` (an SOF taken by the front end) latches from ``height`` a cycle late, as
    the front end does.

    Latency: ``latency`` (the beat is delayed in front until the sums' own 11 cycles, 12 with
    ``registered_rams``, fill it). Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    @staticmethod
    def latency_for(*, latency, lag, lag_beats, max_width, max_height, lanes=1,
                    registered_rams=False, ecp5_block_rams=False):
        return latency

    def __init__(self, *, latency, lag, lag_beats, max_width, max_height, lanes=1,
                 registered_rams=False, ecp5_block_rams=False):
        self.lag, self.lag_beats, self.lanes = lag, lag_beats, lanes
        self.max_width, self.max_height = max_width, max_height
        self.registered_rams, self.ecp5_block_rams = registered_rams, ecp5_block_rams
        self._lines = _line_buffers(lag=lag, max_width=max_width, lanes=lanes,
                                    registered_rams=registered_rams,
                                    ecp5_block_rams=ecp5_block_rams)
        self.delay = latency - _OWN_LATENCY - (LineBuffers.latency_for(**self._lines) - 1)
        if self.delay < 0 or lag < REACH:
            raise ValueError(f"HarrisSums needs lag >= {REACH} and a latency of at least "
                             f"{latency - self.delay}, not lag {lag} and latency {latency}")
        #: The centre row whose rows below reach past the frame (height - REACH).
        self._last_centre_row = Signal(range(-REACH, max_height), reset_less=True)
        super().__init__({
            "i": In(stream.Signature(beat_layout(lanes))),
            "o": Out(stream.Signature(data.ArrayLayout(harris_layout, lanes))),
            "height": In(range(max_height + 1)),
            "start": In(1),
        }, latency=latency, lag=lag, lag_beats=lag_beats, max_width=max_width,
            max_height=max_height, lanes=lanes, registered_rams=registered_rams,
            ecp5_block_rams=ecp5_block_rams)

    def elaborate(self, platform):
        # The frame's height is latched as the front end latches it: the input a cycle late,
        # on every cycle, stalled or not, so outside the stall rule's enable.
        m = Module()
        m.submodules.sums = super().elaborate(platform)
        height = Signal.like(self.height, reset_less=True)
        m.d.sync += height.eq(self.height)
        with m.If(self.start):
            m.d.sync += self._last_centre_row.eq(height - REACH)
        return m

    def logic(self, m):
        lanes = self.lanes
        beat = self.i.payload
        # The centre row of the columns arriving: 0 with the output's SOF (the newest beat is
        # then ``lag`` lines below it), one more after each line's end.
        next_row = Signal(range(-1, self.max_height + self.lag + 2))
        row = Signal.like(next_row)
        m.d.comb += row.eq(Mux(beat.tags[0].sof, 0, next_row))
        with m.If(self.i.valid):
            m.d.sync += next_row.eq(row + beat.tags[0].line_end)

        rest = Signal(_REST)
        m.d.comb += [rest.line_end.eq(beat.tags[0].line_end),
                     rest.top.eq(row == BLOCK_RADIUS),
                     rest.bottom.eq(row == self._last_centre_row)]
        valid = delayed(m, self.i.valid, self.delay, "input_valid")
        pixels = delayed(m, beat.pixels, self.delay, "input_pixels", **DATA)
        rest = delayed(m, rest, self.delay, "input_rest", shape=_REST)

        m.submodules.line_buffers = lines = self.enclose(LineBuffers(
            data.ArrayLayout(PIXEL_BITS, lanes), **self._lines))
        m.d.comb += [
            lines.i.valid.eq(valid),
            lines.i.payload.value.eq(pixels),
            lines.i.payload.line_end.eq(rest.line_end),
            lines.i.payload.rest.eq(rest),
            lines.o.ready.eq(self.o.ready),
        ]
        columns = self._columns(m, lines)
        valid = delayed(m, lines.o.valid, 1, "column_valid")
        column_sums = self._column_sums(m, columns)
        valid = delayed(m, valid, 5, "column_sums_valid")
        self._block_sums(m, column_sums, valid)
        m.d.sync += self.o.valid.eq(delayed(m, valid, 3, "block_sums_valid"))

    def _columns(self, m, lines):
        """The parts of each pixel column as it arrives, in a shift register by pixel age
        (as the window's taps): element ``age`` is the column ``age`` pixels behind the
        newest of the beat, up to the oldest a lane's derivative needs."""
        lanes, lag = self.lanes, self.lag
        column, rest = lines.o.payload.column, lines.o.payload.rest
        previous_line_end = Signal()   # of the beat before: this one starts a line
        with m.If(lines.o.valid):
            m.d.sync += previous_line_end.eq(rest.line_end)
        arriving = []
        for lane in range(lanes):
            pixel = {dy: column[lag - dy][lane] for dy in range(-REACH, REACH + 1)}
            # The row one past the frame's first (last) row is the one on the other side.
            pixel[-REACH] = Mux(rest.top, pixel[2 - REACH], pixel[-REACH])
            pixel[REACH] = Mux(rest.bottom, pixel[REACH - 2], pixel[REACH])
            parts = Signal(_COLUMN, name=f"column_parts_{lane}")
            for index, dy in enumerate(range(-BLOCK_RADIUS, BLOCK_RADIUS + 1)):
                m.d.comb += [
                    parts.smooth[index].eq(pixel[dy - 1] + 2 * pixel[dy] + pixel[dy + 1]),
                    parts.slope[index].eq(pixel[dy + 1] - pixel[dy - 1]),
                ]
            m.d.comb += [parts.first.eq(previous_line_end if lane == 0 else 0),
                         parts.last.eq(rest.line_end if lane == lanes - 1 else 0)]
            arriving.append(parts)
        chain = [Signal(_COLUMN, name=f"column_p{age}", **DATA) for age in range(lanes + 2)]
        with m.If(lines.o.valid):
            for age, register in enumerate(chain):
                m.d.sync += register.eq(arriving[lanes - 1 - age] if age < lanes
                                        else chain[age - lanes])
        return chain

    def _column_sums(self, m, chain):
        """Per lane, the sums of Ix^2, Iy^2 and Ix Iy down the block's column one pixel
        behind the lane's newest (its neighbours have arrived): 5 cycles."""
        sums = []
        for lane in range(self.lanes):
            age = self.lanes - lane                    # the column between its neighbours
            after, centre, before = chain[age - 1], chain[age], chain[age + 1]
            squares = {"a": [], "b": [], "c": []}
            for row in range(_ROWS):
                left, right = _neighbours(before, centre, after, "smooth", row)
                ix = delayed(m, right - left, 1, f"ix_{lane}_{row}", **DATA)
                left, right = _neighbours(before, centre, after, "slope", row)
                iy = delayed(m, left + 2 * centre.slope[row] + right, 1, f"iy_{lane}_{row}",
                             **DATA)
                for name, product in (("a", ix * ix), ("b", iy * iy), ("c", ix * iy)):
                    squares[name].append(delayed(m, product, 1, f"{name}_{lane}_{row}",
                                                 **DATA))
            sums.append({name: pipelined_tree(m, values, lambda p, q: p + q,
                                              f"column_{name}_{lane}")[0]
                         for name, values in squares.items()})
        return sums

    def _block_sums(self, m, column_sums, valid):
        """The sums over the block: each lane's seven column sums around its output pixel,
        in a shift register of column sums by pixel age (less one: a column's sums are
        complete one pixel after it arrived); 4 cycles."""
        lanes = self.lanes
        age_of = {(lane, dx): pixel_age(lanes, self.lag_beats, lane, dx) - 1
                  for lane in range(lanes) for dx in range(-BLOCK_RADIUS, BLOCK_RADIUS + 1)}
        for name in ("a", "b", "c"):
            newest = [sums[name] for sums in column_sums]
            chain = [Signal.like(newest[0], name=f"block_{name}_p{age}")
                     for age in range(max(age_of.values()) + 1)]
            with m.If(valid):
                for age, register in enumerate(chain):
                    m.d.sync += register.eq(newest[lanes - 1 - age] if age < lanes
                                            else chain[age - lanes])
            for lane in range(lanes):
                total, _ = pipelined_tree(
                    m, [chain[age_of[lane, dx]] for dx in range(-BLOCK_RADIUS, BLOCK_RADIUS + 1)],
                    lambda p, q: p + q, f"block_{name}_{lane}")
                m.d.comb += getattr(self.o.payload[lane], name).eq(total)
