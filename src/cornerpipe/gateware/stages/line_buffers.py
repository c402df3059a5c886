"""Line buffers: the last ``count`` lines of a stream, one column at a time."""

from amaranth.hdl import Mux, Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ...spec import check_integer
from ..layouts import columns_layout, line_buffers_layout
from ..pipeline import DATA, Stage, delayed
from .line_memory import DP16KDLineMemory, LineMemory, in_dp16kd_blocks

__all__ = ["LineBuffers"]


class LineBuffers(Stage):
    """``count`` line buffers of ``depth`` entries, cascaded in one block-RAM memory.

    For each input beat the output beat carries the *column*: the beat's ``value`` (element 0)
    and the values at the same column on the ``count`` previous lines (element k is k lines
    old). All buffers share one address, so they live side by side in one memory ``count``
    elements wide: each beat reads the column at its address and writes it back shifted by one
    line, with the new value in front. ``line_end`` marks a line's last beat: the address counts
    from 0 after it (and after a reset), so a line may be any length up to ``depth``. The
    address a beat reads is thus a register, worked out from the beats before it: with many
    lanes one address drives dozens of block RAMs, and must not wait for an adder first.

    ``rest`` is carried along unchanged, so that the caller's tags stay with their column.

    With ``registered``, the memory's read port has a register behind it (see
    :mod:`.line_memory`): on FPGAs whose block RAMs are slow to deliver their data (ECP5: over
    4 ns) nothing then waits for the memory but that register. ``ecp5`` puts it in ECP5
    ``DP16KD`` blocks (``registered`` is then implied), unless the lines are short enough for
    LUT RAM (``ECP5_LUT_RAM_DEPTH``).

    Latency: 1 cycle (the memory's synchronous read), 2 with ``registered``. Stall rule: the
    :class:`~..pipeline.Stage`'s; the read port is enabled only while the pipeline advances,
    which holds the column in place during a stall.

    A column is written back when it leaves, ``latency`` cycles after its address was read,
    while the beat then arriving reads its own address. That is another address as long as a
    line has more than ``latency`` beats (:func:`~..geometry.min_width` sees to it), so a
    port never reads a word in the cycle it is written.
    """

    @staticmethod
    def latency_for(*, count, depth, rest_shape, registered=False, ecp5=False):
        return 2 if registered or ecp5 else 1

    def __init__(self, value_shape, *, count, depth, rest_shape, registered=False, ecp5=False):
        self.count = check_integer("count", count, least=1)
        self.depth = check_integer("depth", depth, least=2)
        self.ecp5 = ecp5
        self.registered = registered or ecp5
        self._value_shape = value_shape
        super().__init__({
            "i": In(stream.Signature(line_buffers_layout(value_shape, rest_shape))),
            "o": Out(stream.Signature(columns_layout(value_shape, count, rest_shape))),
        }, count=count, depth=depth, rest_shape=rest_shape, registered=registered, ecp5=ecp5)

    def fed_by(self, beats, ready):
        """The statements that feed these buffers from ``beats``, a stream of pixel beats
        (``pixels``, ``threshold``, ``tags``), carrying the threshold and tags as ``rest``, and
        take ``ready`` from what reads the columns: what a stage that keeps lines of the
        picture does first."""
        return [
            self.i.valid.eq(beats.valid),
            self.i.payload.value.eq(beats.payload.pixels),
            self.i.payload.line_end.eq(beats.payload.tags[0].line_end),
            self.i.payload.rest.threshold.eq(beats.payload.threshold),
            self.i.payload.rest.tags.eq(beats.payload.tags),
            self.o.ready.eq(ready),
        ]

    def _lanes(self):
        """The memory word, and per lane a function that takes the lane's part of a value, or
        of a word (its lines, newest first), or of a column: a word is laid out by lanes, as
        the value is.

        A value that is an array of several lanes (pixels, or the NMS's candidates) keeps each
        lane's history together, its older lines side by side. A wide memory is many blocks
        side by side (46 DP16KD blocks at 8 lanes on ECP5), so each lane's column, and the
        write-back that moves it a line older, then lie in neighbouring blocks, which
        placement can put beside the lane's logic, instead of one line of every lane in each
        block and every lane's column spread over all of them (8 lanes on the ECP5-85k,
        nextpnr seeds 1, 2, 3: 140.7, 138.7, 119.4 MHz against 127.0, 141.3, 126.2). A value
        of one lane is its own history, as before."""
        shape = self._value_shape
        if isinstance(shape, data.ArrayLayout) and shape.length > 1:
            stored = data.ArrayLayout(data.ArrayLayout(shape.elem_shape, self.count),
                                      shape.length)
            return stored, [lambda part, lane=lane: part[lane] for lane in range(shape.length)]
        return data.ArrayLayout(shape, self.count), [lambda whole: whole]

    def logic(self, m):
        stored, lanes = self._lanes()
        if in_dp16kd_blocks(self.depth, self.ecp5):
            memory = DP16KDLineMemory(stored.size, self.depth)
        else:
            memory = LineMemory(stored.size, self.depth, registered=self.registered)
        m.submodules.memory = memory

        read_address = Signal(range(self.depth))  # of the next beat to come in
        address = Signal(range(self.depth))       # of the beat now read
        value = Signal(self._value_shape, **DATA)
        # The read port is enabled as the stage is: a stall holds the column being read.
        m.d.comb += [memory.read_addr.eq(read_address), memory.read_en.eq(self.o.ready)]
        valid = Signal()                          # of the beat now read
        rest = Signal.like(self.o.payload.rest)
        m.d.sync += [
            valid.eq(self.i.valid),
            value.eq(self.i.payload.value),
            rest.eq(self.i.payload.rest),
        ]
        with m.If(self.i.valid):
            m.d.sync += [address.eq(read_address),
                         read_address.eq(Mux(self.i.payload.line_end, 0, read_address + 1))]

        # The beat whose column the memory delivers now, and so leaves now.
        wait = self.latency - 1
        leaving_valid = delayed(m, valid, wait, "valid")
        leaving_value = delayed(m, value, wait, "value", **DATA)
        leaving_address = delayed(m, address, wait, "address")
        m.d.comb += [self.o.valid.eq(leaving_valid),
                     self.o.payload.rest.eq(delayed(m, rest, wait, "rest"))]
        older = Signal(stored)
        m.d.comb += older.eq(memory.read_data)
        column = self.o.payload.column
        m.d.comb += column[0].eq(leaving_value)
        for lane in lanes:
            for age in range(self.count):
                m.d.comb += lane(column[age + 1]).eq(lane(older)[age])

        # The leaving column is written back one line older, with the new value in front.
        # The write is not gated by the stall: while the pipeline stands, the leaving beat,
        # its address and the column read for it all hold, so a stalled write stores the same
        # word at the same address as the one when the pipeline moves on, and no read comes
        # in between (the read port is disabled while stalled). Gated, the enable was the
        # pipeline's enable register through a gate to every block RAM of the buffers: the
        # critical path at 8 lanes on the ECP5 (2.4 + 2.2 ns of routing, 189.9 MHz).
        newer = Signal(stored)
        m.d.comb += [
            memory.write_addr.eq(leaving_address),
            memory.write_en.eq(leaving_valid),
            memory.write_data.eq(newer),
        ]
        for lane in lanes:
            m.d.comb += lane(newer)[0].eq(lane(leaving_value))
            for age in range(1, self.count):
                m.d.comb += lane(newer)[age].eq(lane(older)[age - 1])
