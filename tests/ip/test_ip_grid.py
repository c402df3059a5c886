"""The IP core with a grid, in Amaranth's simulator, set up through its AXI4-Lite registers only:
CONFIG names the grid, the GRID registers refuse values out of range, and a frame's keypoint
stream gives the golden selection (cornerpipe.grid.select on the model's corners) beat for
beat, with stalls on the keypoint reader."""

import types

import numpy as np
import pytest
from amaranth.sim import Simulator
from test_axi_lite import read, write

import cornerpipe
from cornerpipe import grid
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi import FastIP
from cornerpipe.gateware.axi.lite import AXI_LITE_MEMBERS, OKAY, SLVERR
from cornerpipe.gateware.axi.registers import register_map
from cornerpipe.gateware.geometry import GRID_MIN_CELL_WIDTH
from cornerpipe.sim.amaranth import pauses
from real_images import photo_crop

pytestmark = pytest.mark.amaranth_sim

CONFIG = ProcessorConfig.create(max_width=32, max_height=24, grid_max_per_cell=2)
OFFSETS = {register.name: register.offset for register in register_map(CONFIG)}
CELLS = (13, 7, 2)      # cells that divide neither side, the build's most per cell
THRESHOLD = 10


def test_keypoints_through_the_registers():
    image = np.ascontiguousarray(photo_crop("gravel")[0:24, 0:32])
    height, width = image.shape
    ip = FastIP(CONFIG)
    slave = types.SimpleNamespace(**{name: getattr(ip, f"s_axi_ctrl_{name}")
                                     for name, _, _ in AXI_LITE_MEMBERS})
    keypoints = []
    answers = {}
    configured = [False]

    async def registers(ctx):
        answers["config"], _ = await read(ctx, slave, OFFSETS["CONFIG"])
        answers["too_many"] = await write(ctx, slave, OFFSETS["GRID_PER_CELL"], 3)
        # Narrower than the grid's memory has words for.
        answers["too_narrow"] = await write(ctx, slave, OFFSETS["GRID_CELL_WIDTH"],
                                            GRID_MIN_CELL_WIDTH - 1)
        for name, value in (("THRESHOLD", THRESHOLD), ("WIDTH", width), ("HEIGHT", height),
                            ("GRID_CELL_WIDTH", CELLS[0]), ("GRID_CELL_HEIGHT", CELLS[1]),
                            ("GRID_PER_CELL", CELLS[2]), ("CONTROL", 1)):
            assert await write(ctx, slave, OFFSETS[name], value) == OKAY, name
        configured[0] = True

    async def video(ctx):
        while not configured[0]:
            await ctx.tick()
        for y in range(height):
            for x in range(width):
                ctx.set(ip.s_axis_video_tdata, int(image[y, x]))
                ctx.set(ip.s_axis_video_tuser, int(x == 0 and y == 0))
                ctx.set(ip.s_axis_video_tlast, int(x == width - 1))
                ctx.set(ip.s_axis_video_tvalid, 1)
                *_, ready = await ctx.tick().sample(ip.s_axis_video_tready)
                while not ready:
                    *_, ready = await ctx.tick().sample(ip.s_axis_video_tready)
        ctx.set(ip.s_axis_video_tvalid, 0)

    async def reader(ctx):
        ctx.set(ip.m_axis_dense_tready, 1)
        stall = pauses(0.3, 4)
        for _ in range(20_000):
            ready = not next(stall)
            ctx.set(ip.m_axis_keypoints_tready, ready)
            *_, valid, last, word = await ctx.tick().sample(
                ip.m_axis_keypoints_tvalid, ip.m_axis_keypoints_tlast,
                ip.m_axis_keypoints_tdata)
            if valid and ready:
                keypoints.append((last, word))
                if last:
                    return
        raise AssertionError(f"no end beat after 20000 cycles, {len(keypoints)} keypoints")

    simulator = Simulator(ip)
    simulator.add_clock(1e-8)
    simulator.add_testbench(registers)
    simulator.add_testbench(video, background=True)
    simulator.add_testbench(reader)
    simulator.run()

    assert (answers["config"] >> 18) & 0x1F == 2
    assert answers["too_many"] == SLVERR and answers["too_narrow"] == SLVERR
    main = cornerpipe.corner_maps(image, THRESHOLD, backend="reference").corners()
    chosen = main[grid.select(main, None, grid.resolve_grid(
        CELLS[:2], threshold=THRESHOLD, per_cell=CELLS[2]))]
    assert 0 < len(chosen) < len(main)
    *listed, (last, count) = keypoints
    assert last and count == len(chosen)
    assert [(word & 0xFFFF, word >> 16 & 0xFFFF, word >> 32) for _, word in listed] == \
        list(zip(chosen.x.tolist(), chosen.y.tolist(), chosen.score.tolist()))
