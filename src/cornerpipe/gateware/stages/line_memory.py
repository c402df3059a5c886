"""The block RAM behind the line buffers: one write port, one read port, one address each.

:class:`LineMemory` infers the block RAM from an Amaranth memory (any FPGA, and simulation);
:class:`DP16KDLineMemory` instantiates Lattice ECP5 ``DP16KD`` blocks with their output
register. On ECP5 a block RAM delivers its data over 4 ns after the clock edge without that
register and 0.7 ns with it (nextpnr's timing database, speed grade 8), and Yosys does not map
a register behind a memory into the block, so the primitive is placed by hand. Both have the
same ports and cycle behaviour: ``read_data`` is the word at the ``read_addr`` of one enabled
cycle (``read_en``) on the next enabled cycle, or with ``registered`` on the one after that
(:meth:`.LineBuffers.latency_for` is that count).
"""

from amaranth.hdl import ClockSignal, Const, Instance, Module, Signal
from amaranth.lib import wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

__all__ = ["LineMemory", "DP16KDLineMemory", "dp16kd_data_width", "in_dp16kd_blocks",
           "ECP5_LUT_RAM_DEPTH", "DP16KD_MAX_DEPTH"]

#: The words of an ECP5 LUT RAM (TRELLIS_DPR16X4). Yosys puts a memory no deeper in LUT RAM,
#: which reads fast, rather than in an 18 kbit block; it stays inferred.
ECP5_LUT_RAM_DEPTH = 16


def in_dp16kd_blocks(depth, ecp5_block_rams):
    """Whether a line of ``depth`` words is instantiated in DP16KD blocks: with
    ``ecp5_block_rams``, a line deeper than a LUT RAM (a shorter one stays inferred)."""
    return ecp5_block_rams and depth > ECP5_LUT_RAM_DEPTH


def _signature(width, depth):
    return {
        "read_addr": In(range(depth)), "read_en": In(1), "read_data": Out(width),
        "write_addr": In(range(depth)), "write_en": In(1), "write_data": In(width),
    }


class LineMemory(wiring.Component):
    """An inferred block RAM, ``width`` bits by ``depth`` words; with ``registered``, a
    register behind its read port that loads on the same enable as the read."""

    def __init__(self, width, depth, *, registered=False):
        self.width, self.depth, self.registered = width, depth, registered
        super().__init__(_signature(width, depth))

    def elaborate(self, platform):
        m = Module()
        # The line buffers never read an address in the cycle it is written (see
        # LineBuffers). no_rw_check tells Yosys so, instead of letting it build collision
        # logic around the block RAM (about 100 flip-flops per memory on iCE40).
        m.submodules.memory = memory = Memory(shape=self.width, depth=self.depth, init=[],
                                              attrs={"no_rw_check": 1})
        read = memory.read_port()
        write = memory.write_port()
        m.d.comb += [read.addr.eq(self.read_addr), read.en.eq(self.read_en),
                     write.addr.eq(self.write_addr), write.en.eq(self.write_en),
                     write.data.eq(self.write_data)]
        if self.registered:
            with m.If(self.read_en):
                m.d.sync += self.read_data.eq(read.data)
        else:
            m.d.comb += self.read_data.eq(read.data)
        return m


#: DP16KD port widths by the depth they allow (Lattice TN1264): 1024 x 18 ... 16384 x 1.
_DP16KD_MODES = ((1024, 18), (2048, 9), (4096, 4), (8192, 2), (16384, 1))
#: The most words a DP16KD port holds.
DP16KD_MAX_DEPTH = _DP16KD_MODES[-1][0]


def dp16kd_data_width(depth):
    """The widest DP16KD port mode that holds ``depth`` words."""
    for words, width in _DP16KD_MODES:
        if depth <= words:
            return width
    raise ValueError(f"a line of {depth} words is deeper than a DP16KD (16384 words)")


class DP16KDLineMemory(wiring.Component):
    """The same memory as ``LineMemory(width, depth, registered=True)`` in ECP5 ``DP16KD``
    blocks side by side: port A writes, port B reads through its output register
    (``REGMODE_B = "OUTREG"``). The read enables the port (``CEB``) and the output register
    (``OCEB``) alike, as the fabric register of LineMemory loads with the read.

    For synthesis only: simulators need a model of the primitive (``dp16kd_model.v`` in this
    package is one, used by the Verilator builds).
    """

    def __init__(self, width, depth):
        self.width, self.depth = width, depth
        self.block_width = dp16kd_data_width(depth)
        self.blocks = -(-width // self.block_width)
        super().__init__(_signature(width, depth))

    def _address_pins(self, port, address):
        """The address pins of one port: the word address sits above the bits that select
        within a word (or, at 18 bits wide, the byte enables, 1 on the write port)."""
        low_bits = {18: 4, 9: 3, 4: 2, 2: 1, 1: 0}[self.block_width]
        pins = {}
        for bit in range(14):
            if bit >= low_bits:
                value = address[bit - low_bits] if bit - low_bits < len(address) else 0
            elif self.block_width == 18 and bit < 2:
                value = 1 if port == "A" else 0    # byte enables: write both bytes
            else:
                value = 0
            pins[f"i_AD{port}{bit}"] = Const(value, 1) if isinstance(value, int) else value
        return pins

    def elaborate(self, platform):
        m = Module()
        read_data = Signal(self.blocks * self.block_width)
        write_data = Signal(self.blocks * self.block_width)
        m.d.comb += [write_data.eq(self.write_data),
                     self.read_data.eq(read_data[:self.width])]
        for block in range(self.blocks):
            bits = range(block * self.block_width, (block + 1) * self.block_width)
            data_pins = {}
            for pin, bit in enumerate(bits):
                data_pins[f"i_DIA{pin}"] = write_data[bit]
                data_pins[f"o_DOB{pin}"] = read_data[bit]
            m.submodules[f"block{block}"] = Instance(
                "DP16KD",
                p_DATA_WIDTH_A=self.block_width, p_DATA_WIDTH_B=self.block_width,
                p_REGMODE_A="NOREG", p_REGMODE_B="OUTREG",
                p_RESETMODE="SYNC", p_ASYNC_RESET_RELEASE="SYNC",
                p_CSDECODE_A="0b000", p_CSDECODE_B="0b000",
                p_WRITEMODE_A="NORMAL", p_WRITEMODE_B="NORMAL", p_GSR="AUTO",
                i_CLKA=ClockSignal(), i_CEA=Const(1), i_OCEA=Const(0), i_WEA=self.write_en,
                i_RSTA=Const(0), i_CSA0=Const(0), i_CSA1=Const(0), i_CSA2=Const(0),
                i_CLKB=ClockSignal(), i_CEB=self.read_en, i_OCEB=self.read_en, i_WEB=Const(0),
                i_RSTB=Const(0), i_CSB0=Const(0), i_CSB1=Const(0), i_CSB2=Const(0),
                **self._address_pins("A", self.write_addr),
                **self._address_pins("B", self.read_addr),
                **data_pins)
        return m
