"""An AXI4-Lite slave whose registers are a register map (:mod:`.registers`)."""

from amaranth.hdl import C, Cat, Module, Mux, ResetSignal, Signal
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

from .registers import DATA_BITS

__all__ = ["ADDRESS_BITS", "OKAY", "SLVERR", "AXI_LITE_MEMBERS", "register_layout",
           "AxiLiteRegisters"]

#: Byte address bits: a 256-byte window.
ADDRESS_BITS = 8
OKAY, SLVERR = 0b00, 0b10

#: The slave's side of the five AXI4-Lite channels: (name, direction, width). The names are
#: the AXI signal names without their interface prefix.
AXI_LITE_MEMBERS = (
    ("awaddr", In, ADDRESS_BITS), ("awprot", In, 3), ("awvalid", In, 1), ("awready", Out, 1),
    ("wdata", In, DATA_BITS), ("wstrb", In, DATA_BITS // 8), ("wvalid", In, 1),
    ("wready", Out, 1),
    ("bresp", Out, 2), ("bvalid", Out, 1), ("bready", In, 1),
    ("araddr", In, ADDRESS_BITS), ("arprot", In, 3), ("arvalid", In, 1), ("arready", Out, 1),
    ("rdata", Out, DATA_BITS), ("rresp", Out, 2), ("rvalid", Out, 1), ("rready", In, 1),
)


def register_layout(register):
    """A register's fields as a 32-bit layout, so that the gateware names them as the map."""
    return data.FlexibleLayout(DATA_BITS, {field.name: data.Field(field.width, field.lsb)
                                           for field in register.fields})


def _port(register):
    return register.name.lower()


class AxiLiteRegisters(wiring.Component):
    """The registers of ``registers`` (a register map) behind an AXI4-Lite slave.

    Ports: the AXI4-Lite channels (:data:`AXI_LITE_MEMBERS`); per register, named as the
    register in lower case and laid out by its fields: a ``"rw"`` register is an output (its
    value; a ``pulse`` field is 1 for the one cycle after a 1 is written to it, and a write
    that sets a pulse bit leaves the register's other fields as they are), a ``"ro"``
    register an input (what reads give), a ``"w1c"`` register an output and an input
    ``<name>_set`` of the bits to set (a set wins over a clear in the same cycle). An output
    holds its fields' bits only: the others are 0.

    A write takes its address and its data in either order, then answers on B the cycle
    after it has both; a read answers on R the cycle after its address. One write and one
    read are served at a time, each held until its ready; BVALID and RVALID are low in every
    cycle of reset (AMBA: a slave's valid is low while ARESETn is low). A write answers
    SLVERR and changes nothing when its address is unmapped, unaligned or read-only, when it
    does not write the whole word (the registers are 32-bit: partial writes would need a
    merge, and checks of it, that cost more than the rest of the slave), when it sets bits
    outside the register's fields (on every register, write-1-to-clear ones too), or
    when ``checks[name](value)`` (an Amaranth expression of the value written, as wide as
    the register's fields reach, for the registers named in ``checks``) is false. A read of
    an unmapped or unaligned address answers SLVERR and 0.

    The AXI ``prot`` inputs are accepted and ignored: every access is served alike.
    """

    def __init__(self, registers, *, checks=None):
        self.registers = tuple(registers)
        self.checks = dict(checks or {})
        names = {register.name for register in self.registers}
        for name in self.checks:
            if name not in names:
                raise ValueError(f"checks names a register that is not in the map: {name!r}")
        offsets = [register.offset for register in self.registers]
        if len(set(offsets)) != len(offsets) or max(offsets) >= 1 << ADDRESS_BITS:
            raise ValueError(f"register offsets must be distinct and below "
                             f"{1 << ADDRESS_BITS:#x}, not {[hex(o) for o in offsets]}")
        members = {name: flow(width) for name, flow, width in AXI_LITE_MEMBERS}
        for register in self.registers:
            layout = register_layout(register)
            init = {field.name: (register.reset & field.mask) >> field.lsb
                    for field in register.fields}
            members[_port(register)] = (In(layout) if register.access == "ro"
                                        else Out(layout, init=init))
            if register.access == "w1c":
                members[f"{_port(register)}_set"] = In(layout)
        super().__init__(members)

    def _fits(self, register, value):
        """Whether ``value`` may be written to ``register``: no bits outside its fields, and
        its check, if any, on the fields' bits."""
        fits = (value & ~register.mask) == 0
        if register.name in self.checks:
            fits &= self.checks[register.name](value[:register.mask.bit_length()])
        return fits

    def elaborate(self, platform):
        m = Module()

        # The write channels: address and data are each taken once and held until both are
        # in; the write is then checked, made and answered from those registers. Neither is
        # taken again before the answer has gone.
        aw_held, w_held = Signal(), Signal()
        wdata = Signal(DATA_BITS)
        whole = Signal()               # all four byte strobes were set
        # The answers are registers, gated by the reset: a register alone would still be
        # valid in the first cycle of a reset.
        bvalid, rvalid = Signal(), Signal()
        m.d.comb += [self.bvalid.eq(bvalid & ~ResetSignal()),
                     self.rvalid.eq(rvalid & ~ResetSignal()),
                     self.awready.eq(~aw_held & ~bvalid),
                     self.wready.eq(~w_held & ~bvalid)]
        # Which register the address names, and whether the data fits each register, are
        # worked out as they are taken, so that the write itself waits for neither.
        writable = [register for register in self.registers if register.access != "ro"]
        aligned = Signal()
        named = {register.name: Signal(name=f"{_port(register)}_named")
                 for register in writable}
        fits = {register.name: Signal(name=f"{_port(register)}_fits") for register in writable}
        with m.If(self.awvalid & self.awready):
            m.d.sync += [aw_held.eq(1), aligned.eq(self.awaddr[:2] == 0)]
            for register in writable:
                m.d.sync += named[register.name].eq(self.awaddr[2:] == register.offset >> 2)
        with m.If(self.wvalid & self.wready):
            m.d.sync += [w_held.eq(1), wdata.eq(self.wdata), whole.eq(self.wstrb.all())]
            for register in writable:
                m.d.sync += fits[register.name].eq(self._fits(register, self.wdata))
        with m.If(self.bvalid & self.bready):
            m.d.sync += bvalid.eq(0)
        write = aw_held & w_held & whole & aligned
        with m.If(aw_held & w_held):
            m.d.sync += [aw_held.eq(0), w_held.eq(0), bvalid.eq(1),
                         self.bresp.eq(SLVERR)]

        # A register holds only its fields' bits: the others are never written, so they stay
        # 0 and synthesis keeps no flip-flop (and no logic reading one) for them.
        for register in writable:
            port = getattr(self, _port(register)).as_value()
            selected = write & named[register.name]
            if register.pulse_mask:
                m.d.sync += port.eq(port & ~register.pulse_mask)
            if register.access == "rw":
                written = wdata & register.mask
                if register.pulse_mask:
                    # A pulse (a soft reset) leaves the other fields (enable) as they are, so
                    # that a driver writes it alone without reading the register first.
                    pulse = wdata & register.pulse_mask
                    written = Mux(pulse.any(), port & ~register.pulse_mask | pulse, written)
                with m.If(selected & fits[register.name]):
                    m.d.sync += [port.eq(written), self.bresp.eq(OKAY)]
            elif register.access == "w1c":
                cleared = Signal.like(port, name=f"{_port(register)}_cleared")
                with m.If(selected & fits[register.name]):
                    m.d.comb += cleared.eq(wdata)
                    m.d.sync += self.bresp.eq(OKAY)
                set_bits = getattr(self, f"{_port(register)}_set").as_value()
                m.d.sync += port.eq((port & ~cleared | set_bits) & register.mask)

        # The read channels: the address is taken when no answer is pending, and answered on
        # the next cycle. The answer is built from groups of four registers: in each group a
        # 4:1 multiplexer on the address bits 3:2, the groups' words ORed, each zeroed unless
        # the address bits above name its group. Measured with yosys against a case on the
        # whole address: about the same on iCE40, about 100 LUTs fewer on ECP5, whose slices
        # have 4:1 multiplexers built in (two LUTs and a PFUMX).
        m.d.comb += self.arready.eq(~rvalid)
        with m.If(self.rvalid & self.rready):
            m.d.sync += rvalid.eq(0)
        index_bits = max(2, max(register.offset >> 2 for register in self.registers).bit_length())
        words = [C(0, DATA_BITS)] * (1 << index_bits)
        mapped = [C(0)] * (1 << index_bits)
        for register in self.registers:
            readable = register.mask & ~register.pulse_mask
            words[register.offset >> 2] = getattr(self, _port(register)).as_value() & readable
            mapped[register.offset >> 2] = C(1)
        index = self.araddr[2:2 + index_bits]
        group = index[2:]
        answer = 0
        for first in range(0, len(words), 4):
            picked = Cat(words[first:first + 4]).word_select(index[:2], DATA_BITS)
            answer |= Mux(group == first >> 2, picked, 0)
        inside = (self.araddr[2 + index_bits:] == 0) & (self.araddr[:2] == 0)
        with m.If(self.arvalid & self.arready):
            m.d.sync += [rvalid.eq(1), self.rdata.eq(0), self.rresp.eq(SLVERR)]
            with m.If(inside):
                m.d.sync += self.rdata.eq(answer)
                with m.If(Cat(mapped).bit_select(index, 1)):
                    m.d.sync += self.rresp.eq(OKAY)
        return m
