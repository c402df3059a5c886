"""The AXI4-Lite slave in Amaranth's simulator: the write channels in either order, answers
held until taken, byte strobes, write-1-to-clear, pulses, and SLVERR for every access the
register map refuses (which changes nothing)."""

import pytest
from amaranth.sim import Simulator

from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi.lite import OKAY, SLVERR, AxiLiteRegisters
from cornerpipe.gateware.axi.registers import register_map
from unused_elaboratables import construction_error

CONFIG = ProcessorConfig.create(max_width=32, max_height=16, lanes=4)
REGISTERS = {register.name: register for register in register_map(CONFIG)}
ORDERS = ("together", "aw_first", "w_first")


def offset(name):
    return REGISTERS[name].offset


async def offer(ctx, channels):
    """Raise the valid of each (valid, ready) channel and lower it after its handshake."""
    pending = list(channels)
    for valid, _ in pending:
        ctx.set(valid, 1)
    while pending:
        sampled = await ctx.tick().sample(*(ready for _, ready in pending))
        taken = sampled[len(sampled) - len(pending):]
        for channel, was_taken in zip(list(pending), taken):
            if was_taken:
                ctx.set(channel[0], 0)
                pending.remove(channel)


async def take(ctx, valid, ready, payload, hold):
    """Wait for ``valid``, keep ``ready`` low ``hold`` cycles more (checking that valid and
    the payload stay), then take the beat; returns the payload."""
    ctx.set(ready, 0)
    while not ctx.get(valid):
        await ctx.tick()
    held = [ctx.get(signal) for signal in payload]
    for _ in range(hold):
        await ctx.tick()
        assert ctx.get(valid) and [ctx.get(signal) for signal in payload] == held
    ctx.set(ready, 1)
    sampled = await ctx.tick().sample(valid, *payload)
    ctx.set(ready, 0)
    assert sampled[len(sampled) - len(payload) - 1]
    return held


async def write(ctx, dut, address, data, *, strobes=0xF, order="together", hold=0):
    """One write with its address and data offered in ``order``; returns BRESP."""
    ctx.set(dut.awaddr, address)
    ctx.set(dut.wdata, data)
    ctx.set(dut.wstrb, strobes)
    aw, w = (dut.awvalid, dut.awready), (dut.wvalid, dut.wready)
    for group in {"together": [[aw, w]], "aw_first": [[aw], [w]],
                  "w_first": [[w], [aw]]}[order]:
        await offer(ctx, group)
    [resp] = await take(ctx, dut.bvalid, dut.bready, [dut.bresp], hold)
    return resp


async def read(ctx, dut, address, *, hold=0):
    """One read: (RDATA, RRESP)."""
    ctx.set(dut.araddr, address)
    await offer(ctx, [(dut.arvalid, dut.arready)])
    data, resp = await take(ctx, dut.rvalid, dut.rready, [dut.rdata, dut.rresp], hold)
    return data, resp


def simulate(testbench, checks=None):
    dut = AxiLiteRegisters(register_map(CONFIG), checks=checks)
    sim = Simulator(dut)
    sim.add_clock(1e-6)

    async def bench(ctx):
        await testbench(ctx, dut)
    sim.add_testbench(bench)
    sim.run()


@pytest.mark.parametrize("order", ORDERS)
def test_a_write_takes_address_and_data_in_either_order(order):
    async def testbench(ctx, dut):
        assert await write(ctx, dut, offset("THRESHOLD"), 77, order=order, hold=2) == OKAY
        assert ctx.get(dut.threshold.value) == 77
        assert await read(ctx, dut, offset("THRESHOLD"), hold=3) == (77, OKAY)
    simulate(testbench)


def test_the_reset_values_are_the_map_s():
    async def testbench(ctx, dut):
        for name in ("THRESHOLD", "WIDTH", "HEIGHT", "MAX_KEYPOINTS", "CONTROL"):
            assert await read(ctx, dut, offset(name)) == (REGISTERS[name].reset, OKAY)
    simulate(testbench)


def test_refused_writes_answer_slverr_and_change_nothing():
    async def testbench(ctx, dut):
        ctx.set(dut.frames.value, 5)
        refused = [(offset("FRAMES"), 9), (offset("ID"), 1), (0x40, 1), (0xFC, 1),
                   (offset("THRESHOLD"), 256),          # a bit outside the field
                   (offset("CONTROL"), 0b100),
                   (offset("WIDTH"), 30)]               # the check: a multiple of 4
        for address, value in refused:
            assert await write(ctx, dut, address, value) == SLVERR, hex(address)
        for name in ("THRESHOLD", "CONTROL", "WIDTH"):
            assert await read(ctx, dut, offset(name)) == (REGISTERS[name].reset, OKAY)
        assert await read(ctx, dut, offset("FRAMES")) == (5, OKAY)
        assert await write(ctx, dut, offset("WIDTH"), 24) == OKAY
        assert await read(ctx, dut, offset("WIDTH")) == (24, OKAY)
    simulate(testbench, checks={"WIDTH": lambda value: value[:2] == 0})


def test_an_unmapped_read_answers_slverr_and_zero():
    async def testbench(ctx, dut):
        for address in (0x40, 0x44, 0xFC):
            assert await read(ctx, dut, address) == (0, SLVERR)
    simulate(testbench)


@pytest.mark.parametrize("misalignment", [1, 2, 3])
def test_an_unaligned_access_answers_slverr_and_changes_nothing(misalignment):
    async def testbench(ctx, dut):
        for name in ("ID", "THRESHOLD", "IRQ_STATUS"):
            address = offset(name) + misalignment
            assert await read(ctx, dut, address) == (0, SLVERR)
            assert await write(ctx, dut, address, 1) == SLVERR
        assert await read(ctx, dut, offset("THRESHOLD")) == (REGISTERS["THRESHOLD"].reset, OKAY)
    simulate(testbench)


@pytest.mark.parametrize("strobes", [0b0001, 0b0111, 0b1110, 0])
def test_a_partial_write_answers_slverr_and_changes_nothing(strobes):
    async def testbench(ctx, dut):
        name = offset("MAX_KEYPOINTS")
        assert await write(ctx, dut, name, 0x0203) == OKAY
        assert await write(ctx, dut, name, 0x0155, strobes=strobes) == SLVERR
        assert await read(ctx, dut, name) == (0x0203, OKAY)
    simulate(testbench)


def test_irq_status_is_write_1_to_clear():
    async def testbench(ctx, dut):
        ctx.set(dut.irq_status_set.as_value(), 0b111)
        await ctx.tick()
        ctx.set(dut.irq_status_set.as_value(), 0)
        assert await read(ctx, dut, offset("IRQ_STATUS")) == (0b111, OKAY)
        assert await write(ctx, dut, offset("IRQ_STATUS"), 0b010) == OKAY
        assert await read(ctx, dut, offset("IRQ_STATUS")) == (0b101, OKAY)
        # Bits outside the fields answer SLVERR and clear nothing, as on every register;
        # the fields' mask clears them all.
        assert await write(ctx, dut, offset("IRQ_STATUS"), 0xFFFF_FFFF) == SLVERR
        assert await read(ctx, dut, offset("IRQ_STATUS")) == (0b101, OKAY)
        assert await write(ctx, dut, offset("IRQ_STATUS"), 0b111) == OKAY
        assert await read(ctx, dut, offset("IRQ_STATUS")) == (0, OKAY)
    simulate(testbench)


def test_an_event_wins_over_a_clear_in_the_same_cycle():
    async def testbench(ctx, dut):
        ctx.set(dut.irq_status_set.frame_done, 1)     # on every cycle of the write
        assert await write(ctx, dut, offset("IRQ_STATUS"), 1) == OKAY
        ctx.set(dut.irq_status_set.frame_done, 0)
        assert await read(ctx, dut, offset("IRQ_STATUS")) == (1, OKAY)
    simulate(testbench)


def test_soft_reset_is_a_pulse_reads_zero_and_keeps_enable():
    async def testbench(ctx, dut):
        pulses = 0
        assert await write(ctx, dut, offset("CONTROL"), 0b01) == OKAY
        ctx.set(dut.awaddr, offset("CONTROL"))
        ctx.set(dut.wdata, 0b10)        # soft_reset alone
        ctx.set(dut.wstrb, 0xF)
        ctx.set(dut.awvalid, 1)
        ctx.set(dut.wvalid, 1)
        ctx.set(dut.bready, 1)
        for _ in range(8):
            *_, pulse = await ctx.tick().sample(dut.control.soft_reset)
            pulses += pulse
            ctx.set(dut.awvalid, 0)
            ctx.set(dut.wvalid, 0)
        assert pulses == 1
        assert ctx.get(dut.control.enable) == 1
        assert await read(ctx, dut, offset("CONTROL")) == (1, OKAY)
    simulate(testbench)


def test_checks_must_name_registers_of_the_map():
    assert construction_error(AxiLiteRegisters, registers=register_map(CONFIG),
                              checks={"WIDE": lambda value: value == 0}) == (
        ValueError, "checks names a register that is not in the map: 'WIDE'")
