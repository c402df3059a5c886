"""Line buffers: the last ``count`` lines of a stream, one column at a time."""

from amaranth.hdl import Mux, Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ..pipeline import KEEP, Stage, delayed
from .line_memory import ECP5_LUT_RAM_DEPTH, DP16KDLineMemory, LineMemory

__all__ = ["LineBuffers"]


class LineBuffers(Stage):
    """``count`` line buffers of ``depth`` entries, cascaded in one block-RAM memory.

    For each input beat the output beat carries the *column*: the beat's ``value`` (element 0)
    and the values at the same column on the ``count`` previous lines (element k is k lines
    old). All buffers share one address, so they live side by side in one memory ``count``
    elements wide: each beat reads the column at its address and writes it back shifted by one
    line, with the new value in front. ``line_start`` marks column 0; the address counts from
    there, so a line may be any length up to ``depth``.

    ``rest`` is carried along unchanged, so that the caller's tags stay with their column.

    With ``registered``, the memory's read port has a register behind it (see
    :mod:`.line_memory`): on FPGAs whose block RAMs are slow to deliver their data (ECP5: over
    4 ns) nothing then waits for the memory but that register. ``ecp5`` puts it in ECP5
    ``DP16KD`` blocks (``registered`` is then implied), unless the lines are short enough for
    LUT RAM (``ECP5_LUT_RAM_DEPTH``).

    With several lanes (a ``value`` that is an array of more than one element) each lane has
    a memory of its own, the lane's lines side by side in it, and its own address and output
    valid flag (``lane_valid``, registers kept apart from their equals, see
    :data:`~..pipeline.KEEP`): a lane's column lies in blocks beside the lane's logic, and no
    address or flag reaches the blocks or the window taps of every lane. With
    ``registered_address`` the read address comes from a register, a cycle after the beat, not
    through a sum and a multiplexer: wide memories are many blocks far apart, and that path
    was the critical one (8 lanes on the ECP5-85k). With ``registered_output`` the output beat
    is registered in the fabric too, behind the block RAM's own register: the route from a
    block RAM to the logic it feeds was the next (3.3 to 4.5 ns, 8 lanes on the ECP5-85k),
    and a register can sit beside the block.

    Latency: 1 cycle (the memory's synchronous read), 2 with ``registered``; 1 more with
    ``registered_address`` and 1 more with ``registered_output``. Stall rule: the
    :class:`~..pipeline.Stage`'s; the read port is enabled only while the pipeline advances,
    which holds the column in place during a stall.

    A column is written back when it leaves, as many cycles after its read as the memory takes
    to deliver it (1, or 2 with ``registered``), while the beat then arriving is read at its
    own address. That is another address as long as a line has more beats than that
    (:func:`~.frame_sync.min_width` sees to it), so a port never reads a word in the cycle it
    is written. A registered address is the unregistered port's, a cycle later, for the writes
    too (bubbles included: a bubble reads the address a beat would have had).
    """

    @staticmethod
    def latency_for(*, registered=False, ecp5=False, registered_address=False,
                    registered_output=False, **_):
        return (2 if registered or ecp5 else 1) + registered_address + registered_output

    def __init__(self, value_shape, *, count, depth, rest_shape, registered=False, ecp5=False,
                 registered_address=False, registered_output=False):
        if not isinstance(count, int) or count < 1:
            raise ValueError(f"count must be a positive integer, not {count!r}")
        if not isinstance(depth, int) or depth < 2:
            raise ValueError(f"depth must be an integer of at least 2, not {depth!r}")
        self.count = count
        self.depth = depth
        self.ecp5 = ecp5
        self.registered = registered or ecp5
        self.registered_address = registered_address
        self.registered_output = registered_output
        self._value_shape = value_shape
        super().__init__({
            "i": In(stream.Signature(data.StructLayout(
                {"value": value_shape, "line_start": 1, "rest": rest_shape}))),
            "o": Out(stream.Signature(data.StructLayout(
                {"column": data.ArrayLayout(value_shape, count + 1), "rest": rest_shape}))),
        }, registered=registered, ecp5=ecp5, registered_address=registered_address,
           registered_output=registered_output)
        parts = len(self._parts())
        #: ``o.valid``, and with several lanes a copy of it per lane, for the registers that
        #: load only with a valid beat (the window's taps, the NMS's shift registers).
        self.lane_valid = [self.o.valid] if parts == 1 else \
            [Signal(name=f"lane_valid_{index}", attrs=KEEP) for index in range(parts)]

    def _parts(self):
        """The value's parts that have a memory of their own: (the memory word's layout, a
        function that takes the part of a value, of a column, or of ``older`` lines). A value
        of several lanes has one per lane (8 lanes on the ECP5-85k, nextpnr seeds 1, 2: 137.6
        and 136.3 MHz against 140.7 and 138.7 with one memory, which was the critical path
        with the read address to all 46 of its blocks); a value of one lane is its own
        history."""
        shape = self._value_shape
        if isinstance(shape, data.ArrayLayout) and shape.length > 1:
            stored = data.ArrayLayout(shape.elem_shape, self.count)
            return [(stored, lambda part, lane=lane: part[lane]) for lane in range(shape.length)]
        return [(data.ArrayLayout(shape, self.count), lambda whole: whole)]

    def _memory(self, width):
        if self.ecp5 and self.depth > ECP5_LUT_RAM_DEPTH:
            return DP16KDLineMemory(width, self.depth)
        return LineMemory(width, self.depth, registered=self.registered)

    def logic(self, m):
        parts = self._parts()
        several = len(parts) > 1
        suffixes = [f"_{index}" if several else "" for index in range(len(parts))]
        memories, addresses = [], []
        for (stored, _), suffix in zip(parts, suffixes):
            m.submodules[f"memory{suffix}"] = memory = self._memory(stored.size)
            address = Signal(range(self.depth), name=f"address{suffix}")  # of the beat now read
            next_address = Mux(self.i.payload.line_start, 0, address + 1)
            read_address = next_address
            if self.registered_address:
                read_address = Signal.like(address, name=f"read_address{suffix}")
                m.d.sync += read_address.eq(next_address)
            # The read port is enabled as the stage is: a stall holds the column being read.
            m.d.comb += [memory.read_addr.eq(read_address), memory.read_en.eq(self.o.ready)]
            memories.append(memory)
            addresses.append((address, next_address))
        value = Signal(self._value_shape)
        valid = Signal()                          # of the beat now read
        rest = Signal.like(self.o.payload.rest)
        m.d.sync += [valid.eq(self.i.valid), value.eq(self.i.payload.value),
                     rest.eq(self.i.payload.rest)]
        with m.If(self.i.valid):
            m.d.sync += [address.eq(next_address) for address, next_address in addresses]

        # The beat whose column the memory delivers now, and so leaves now.
        wait = self.latency - 1 - self.registered_output
        leaving_valid = delayed(m, valid, wait, "valid")
        leaving_value = delayed(m, value, wait, "value")
        leaving_addresses = [delayed(m, address, wait, f"address{suffix}")
                             for (address, _), suffix in zip(addresses, suffixes)]
        leaving_rest = delayed(m, rest, wait, "rest")
        leaving_lane_valid = [leaving_valid]
        if several:
            leaving_lane_valid = []
            for index in range(len(parts)):
                copy = Signal(name=f"valid_{index}", attrs=KEEP)
                m.d.sync += copy.eq(self.i.valid)
                leaving_lane_valid.append(delayed(m, copy, wait, f"valid_{index}", attrs=KEEP))
        column = self.o.payload.column
        if self.registered_output:
            column = Signal.like(self.o.payload.column, name="leaving_column")
            m.d.sync += [self.o.valid.eq(leaving_valid), self.o.payload.rest.eq(leaving_rest),
                         self.o.payload.column.eq(column)]
            m.d.sync += [out.eq(leaving) for out, leaving
                         in zip(self.lane_valid, leaving_lane_valid) if out is not self.o.valid]
        else:
            m.d.comb += [self.o.valid.eq(leaving_valid), self.o.payload.rest.eq(leaving_rest)]
            m.d.comb += [out.eq(leaving) for out, leaving
                         in zip(self.lane_valid, leaving_lane_valid) if out is not self.o.valid]
        for (stored, part), memory, leaving_address, lane_valid, suffix in zip(
                parts, memories, leaving_addresses, leaving_lane_valid, suffixes):
            older = Signal(stored, name=f"older{suffix}")
            m.d.comb += older.eq(memory.read_data)
            m.d.comb += part(column[0]).eq(part(leaving_value))
            for age in range(self.count):
                m.d.comb += part(column[age + 1]).eq(older[age])

            # The leaving column is written back one line older, with the new value in front.
            newer = Signal(stored, name=f"newer{suffix}")
            m.d.comb += [
                memory.write_addr.eq(leaving_address),
                memory.write_en.eq(self.o.ready & lane_valid),
                memory.write_data.eq(newer),
            ]
            m.d.comb += newer[0].eq(part(leaving_value))
            for age in range(1, self.count):
                m.d.comb += newer[age].eq(older[age - 1])
