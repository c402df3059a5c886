"""Property set 5: the AXI4-Lite slave of the IP core.

For any master that keeps the AXI4-Lite rules (a valid request held, unchanged, until it is
taken; nothing valid in reset), any values on the registers' inputs and resets at any cycle:
one response per request, each to the request before it (the slave holds at most one write and
one read, and a read answers what the register held when its address was taken); the
valid/ready rules on the B and R channels, BVALID and RVALID low in every cycle of reset; and
the registers change only by an OKAY write (or, for IRQ_STATUS, by its set inputs): an SLVERR
write changes none, a write that sets a pulse bit changes no other field, and no bit outside
the register's fields is ever set.
"""

from amaranth.hdl import Assert, Assume, Cat, Elaboratable, Module, Mux, ResetSignal, Signal, Value
from amaranth.lib.wiring import In

from ...gateware.axi.core import register_checks
from ...gateware.axi.lite import OKAY, SLVERR, AxiLiteRegisters
from ...gateware.axi.registers import register_map
from .common import free, past
from .streams import assert_stream_rules

__all__ = ["AxiLiteBench"]


def _held(m, valid, ready, payload, name):
    """Assume the master's side of a channel: nothing valid in reset, and a valid request held,
    unchanged, until it is taken."""
    reset = ResetSignal()
    waiting = past(m, valid & ~ready & ~reset, f"{name}_waiting")
    was_payload = past(m, payload, f"{name}_payload")
    m.d.comb += Assume(~(reset & valid))
    with m.If(waiting & ~reset):
        m.d.comb += Assume(valid & (payload == was_payload))


def _outstanding(m, taken, answered, name):
    """Requests taken minus answers given since the last reset (0, 1 or 2 is all it needs)."""
    count = Signal(range(-2, 4), name=f"{name}_outstanding")
    with m.If(taken & ~answered):
        m.d.sync += count.eq(count + 1)
    with m.Elif(answered & ~taken):
        m.d.sync += count.eq(count - 1)
    return count


class AxiLiteBench(Elaboratable):
    """The IP's AXI4-Lite slave (its register map and write checks for ``config``) under a
    free master. ``dut`` replaces the slave (a test passes a broken one here)."""

    def __init__(self, config, dut=None):
        self.registers = register_map(config)
        self.dut = dut if dut is not None else AxiLiteRegisters(
            self.registers, checks=register_checks(config))

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        for name, member in dut.signature.members.items():
            if member.flow == In:
                port = Value.cast(getattr(dut, name))
                m.d.comb += port.eq(free(m, len(port), name))
        _held(m, dut.awvalid, dut.awready, Cat(dut.awaddr, dut.awprot), "aw")
        _held(m, dut.wvalid, dut.wready, Cat(dut.wdata, dut.wstrb), "w")
        _held(m, dut.arvalid, dut.arready, Cat(dut.araddr, dut.arprot), "ar")
        m.d.comb += [Assume(~(ResetSignal() & dut.bready)), Assume(~(ResetSignal() & dut.rready))]

        assert_stream_rules(m, dut.bvalid, dut.bready, dut.bresp, "b", axi=True)
        assert_stream_rules(m, dut.rvalid, dut.rready, Cat(dut.rdata, dut.rresp), "r", axi=True)

        aw = dut.awvalid & dut.awready
        w = dut.wvalid & dut.wready
        b = dut.bvalid & dut.bready
        ar = dut.arvalid & dut.arready
        r = dut.rvalid & dut.rready
        # One response per request, in order: at most one request of each kind is held (0 or
        # 1 outstanding), and a response is valid only while its request is outstanding.
        writes, data, reads = (_outstanding(m, aw, b, "aw"), _outstanding(m, w, b, "w"),
                               _outstanding(m, ar, r, "ar"))
        # (The counts are what the ready outputs say: a request is outstanding exactly while
        # its channel is not ready, which is also what makes this an inductive invariant.
        # Not RVALID: it is low in a reset, while the read it answers is still counted.)
        m.d.comb += [
            Assert(writes == ~dut.awready),
            Assert(data == ~dut.wready),
            Assert(reads == ~dut.arready),
        ]
        with m.If(dut.bvalid):
            m.d.comb += [Assert(writes == 1), Assert(data == 1)]
        with m.If(dut.rvalid):
            m.d.comb += Assert(reads == 1)

        # A read answers what its register held when its address was taken (and 0 with
        # SLVERR at an unmapped or unaligned address).
        expected_data = Signal(32)
        expected_resp = Signal(2)
        with m.If(ar):
            m.d.sync += [expected_data.eq(0), expected_resp.eq(SLVERR)]
            for register in self.registers:
                with m.If(dut.araddr == register.offset):
                    value = Value.cast(getattr(dut, register.name.lower()))
                    m.d.sync += [expected_data.eq(value & register.mask & ~register.pulse_mask),
                                 expected_resp.eq(OKAY)]
        with m.If(dut.rvalid):
            m.d.comb += [Assert(dut.rdata == expected_data), Assert(dut.rresp == expected_resp)]

        # The registers change only with an OKAY write, to the register written and to the
        # data written; a write's effect shows in the cycle its response first does.
        address = Signal(8)
        wdata = Signal(32)
        with m.If(aw):
            m.d.sync += address.eq(dut.awaddr)
        with m.If(w):
            m.d.sync += wdata.eq(dut.wdata)
        was_reset = past(m, ResetSignal(), "registers_reset")
        answered = dut.bvalid & ~past(m, dut.bvalid, "bvalid")
        okay = answered & (dut.bresp == OKAY)
        for register in self.registers:
            if register.access == "ro":
                continue
            value = Value.cast(getattr(dut, register.name.lower()))
            before = past(m, value, f"{register.name.lower()}_value")
            this_one = okay & (address == register.offset)
            kept = ~register.pulse_mask & register.mask
            if register.access == "w1c":
                sets = past(m, Value.cast(getattr(dut, f"{register.name.lower()}_set")),
                            f"{register.name.lower()}_sets")
            # (past() loads every cycle: it is called outside the Ifs.)
            # The bits outside the fields are never set.
            m.d.comb += Assert((value & ~register.mask) == 0)
            # (Not in a reset either: its answer is not shown, so a write made at the edge
            # before shows no answer; the reset then undoes it.)
            with m.If(~was_reset & ~ResetSignal()):
                if register.access == "rw":
                    m.d.comb += Assert((value & register.pulse_mask)
                                       == Mux(this_one, wdata & register.pulse_mask, 0))
                    with m.If(this_one & ~(wdata & register.pulse_mask).any()):
                        m.d.comb += Assert((value & kept) == (wdata & kept))
                    with m.Else():
                        m.d.comb += Assert((value & kept) == (before & kept))
                else:   # w1c: only a set input sets a bit, only an OKAY write clears one
                    m.d.comb += Assert(value == (Mux(this_one, before & ~wdata, before) | sets)
                                       & register.mask)
        return m
