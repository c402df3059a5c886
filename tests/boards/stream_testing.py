"""Stream helpers for the protocol engine's parts in Amaranth's simulator: a producer that
offers payloads with random gaps, a consumer that takes them with random stalls, and a run
that ends with its testbenches (or fails as a hang)."""

from amaranth.sim import Simulator

__all__ = ["put", "get", "simulate"]


async def put(ctx, port, payloads, rng, *, gaps=0.3):
    """Offer each of ``payloads`` on ``port`` (a component's input stream) until it is taken,
    ``valid`` low for a random while before each."""
    for payload in payloads:
        while rng.random() < gaps:
            await ctx.tick()
        ctx.set(port.payload, payload)
        ctx.set(port.valid, 1)
        await ctx.tick().until(port.ready)
        ctx.set(port.valid, 0)


async def get(ctx, port, count, rng, *, stalls=0.3):
    """The next ``count`` payloads of ``port`` (a component's output stream), ``ready`` low
    on a random share of the cycles."""
    got = []
    while len(got) < count:
        ready = rng.random() >= stalls
        ctx.set(port.ready, ready)
        *_, valid, payload = await ctx.tick().sample(port.valid, port.payload)
        if ready and valid:
            got.append(payload)
    ctx.set(port.ready, 0)
    return got


def simulate(dut, *testbenches, cycles):
    """Run ``testbenches`` on ``dut`` to their end; more than ``cycles`` clock cycles is a
    hang, and fails."""
    async def watchdog(ctx):
        for _ in range(cycles):
            await ctx.tick()
        raise AssertionError(f"the testbenches did not end in {cycles} cycles")

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    for testbench in testbenches:
        sim.add_testbench(testbench)
    sim.add_testbench(watchdog, background=True)
    sim.run()
