"""The UART receiver and transmitter in Amaranth's simulator: a transmitter's line into a
receiver, at the smallest divisor and an odd one, with gaps and back-to-back bytes."""

import pytest
from amaranth.hdl import Module
from amaranth.sim import Simulator

from cornerpipe.boards.uart import UARTReceiver, UARTTransmitter
from unused_elaboratables import construction_error


@pytest.mark.parametrize("divisor", [4, 9])
def test_bytes_cross_the_line(divisor):
    m = Module()
    m.submodules.tx = tx = UARTTransmitter(divisor)
    m.submodules.rx = rx = UARTReceiver(divisor)
    m.d.comb += rx.rx.eq(tx.tx)
    sent = [0x00, 0xFF, 0x55, 0xA3, 0x01, 0x80, 0x7E]
    got = []

    async def producer(ctx):
        for index, byte in enumerate(sent):
            ctx.set(tx.i.payload, byte)
            ctx.set(tx.i.valid, 1)
            await ctx.tick().until(tx.i.ready)
            ctx.set(tx.i.valid, 0)
            if index == 3:
                await ctx.tick().repeat(3 * divisor)     # a gap; the others back to back

    async def consumer(ctx):
        ctx.set(rx.o.ready, 1)
        while len(got) < len(sent):
            await ctx.tick()
            if ctx.get(rx.o.valid):
                got.append(ctx.get(rx.o.payload))
                assert not ctx.get(rx.framing_error)

    sim = Simulator(m)
    sim.add_clock(1e-6)
    sim.add_testbench(producer)
    sim.add_testbench(consumer)
    sim.run_until(1e-6 * divisor * 10 * (len(sent) + 6))
    assert got == sent


def test_a_low_stop_bit_is_a_framing_error():
    dut = UARTReceiver(4)
    errors = []

    async def line(ctx):
        for bit in [0] * 10 + [1] * 8:                 # a break: start, data and stop all low
            ctx.set(dut.rx, bit)
            for _ in range(4):
                await ctx.tick()
                errors.append(ctx.get(dut.framing_error))
                assert not ctx.get(dut.o.valid)

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(line)
    sim.run()
    assert sum(errors) == 1


@pytest.mark.parametrize("divisor", [3, 4.0, True])
def test_the_divisor_is_checked(divisor):
    for component in (UARTTransmitter, UARTReceiver):
        assert construction_error(component, divisor=divisor) == (
            ValueError, f"divisor must be an integer of at least 4, not {divisor!r}")
