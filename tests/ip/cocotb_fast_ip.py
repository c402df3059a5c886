"""The cocotb bench of the generated IP core (run by test_ip_cocotb.py in Verilator).

cocotbext-axi drives it as an integrator's testbench would: an AxiStreamSource with idle
cycles on the video input, AxiStreamSinks with backpressure on both outputs, an
AxiLiteMaster on the registers. A monitor on every output checks the AXI4-Stream rules on
every cycle. Every frame's pixels and keypoints are compared with the golden model.

The build's parameters come in ``CORNERPIPE_IP_CONFIG`` (JSON); what was compared goes to
the JSON file ``CORNERPIPE_IP_RESULTS``.
"""

import json
import os
import random
from collections import deque
from dataclasses import dataclass, field

import cocotb
import numpy as np
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, RisingEdge, with_timeout
from cocotbext.axi import (
    AxiLiteBus,
    AxiLiteMaster,
    AxiResp,
    AxiStreamBus,
    AxiStreamFrame,
    AxiStreamSink,
    AxiStreamSource,
)

import cornerpipe
from cornerpipe import grid, harris, spec
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi.core import (
    DENSE_WORD_BITS,
    HARRIS_FIELD_BITS,
    KEYPOINT_BITS,
    SCORE_LSB,
    keypoint_bits,
)
from cornerpipe.gateware.axi.registers import (
    MAGIC,
    VERSION,
    config_word,
    grid_registers,
    register_map,
)
from cornerpipe.gateware.geometry import GRID_MIN_CELL_WIDTH
from pictures import picture
from real_images import gray_image

SETTINGS = json.loads(os.environ["CORNERPIPE_IP_CONFIG"])
CONFIG = ProcessorConfig.create(**SETTINGS)
REGISTERS = {register.name: register for register in register_map(CONFIG)}
LANES = CONFIG.lanes
#: The grid's most keypoints per cell (0: a build without the grid), and the cells its
#: registers give out of reset: one of the largest frame, that keeps its best GRID_MOST.
GRID_MOST = CONFIG.grid_max_per_cell
RESET_CELLS = (CONFIG.max_width, CONFIG.max_height, GRID_MOST)
#: The chance per cycle of an idle input cycle and of a stalled output.
IDLE = 0.4
STALL = 0.4
TIMEOUT_US = 2000


@dataclass
class Tally:
    """What the bench compared and how much it stalled, for the closing note."""
    frames: int = 0
    beats: int = 0
    pixels: int = 0
    keypoints: int = 0
    pause_draws: dict = field(default_factory=dict)   # name: [paused, drawn]
    monitors: dict = field(default_factory=dict)      # name: {cycles, valid, stalled, ...}

    def save(self):
        path = os.environ.get("CORNERPIPE_IP_RESULTS")
        if path:
            with open(path, "w") as file:
                json.dump({"frames": self.frames, "beats": self.beats, "pixels": self.pixels,
                           "keypoints": self.keypoints, "pauses": self.pause_draws,
                           "monitors": self.monitors}, file)


TALLY = Tally()


def pauses(name, chance, seed):
    """A pause generator that pauses with ``chance`` and counts what it drew."""
    rng = random.Random(seed)
    counts = TALLY.pause_draws.setdefault(name, [0, 0])
    while True:
        paused = rng.random() < chance
        counts[0] += paused
        counts[1] += 1
        yield paused


async def monitor(dut, prefix, has_tuser, bench):
    """The AXI4-Stream rules on the master ``prefix``: nothing valid while in reset, and once
    valid, tvalid held and tdata/tuser/tlast unchanged until the handshake, unless a soft
    reset (``bench.soft_resetting``, around its write) drops it."""
    valid, ready = getattr(dut, f"{prefix}_tvalid"), getattr(dut, f"{prefix}_tready")
    payload = [getattr(dut, f"{prefix}_{name}")
               for name in ("tdata", "tlast", *(("tuser",) if has_tuser else ()))]
    counts = TALLY.monitors.setdefault(prefix, {"cycles": 0, "not_ready": 0, "valid": 0,
                                                "stalled": 0, "reset_cycles": 0})
    waiting = None          # the payload of a beat offered and not yet taken
    while True:
        await RisingEdge(dut.aclk)
        offered = int(valid.value)
        if not int(dut.aresetn.value):
            # Every cycle aresetn is low, the first one included (AMBA: a master's valid is
            # low while ARESETn is low).
            counts["reset_cycles"] += 1
            assert not offered, f"{prefix}_tvalid is high during reset"
            waiting = None
            continue
        counts["cycles"] += 1
        counts["not_ready"] += not int(ready.value)
        values = [int(signal.value) for signal in payload]
        if waiting is not None and not offered and bench.soft_resetting:
            waiting = None
        if waiting is not None:
            assert offered, f"{prefix}_tvalid fell before the handshake"
            assert values == waiting, f"{prefix} payload changed while stalled"
        if offered:
            counts["valid"] += 1
            taken = int(ready.value)
            counts["stalled"] += not taken
            waiting = None if taken else values
        else:
            waiting = None


async def watch_slave_side(dut):
    """AXI4-Lite's BVALID and RVALID, and s_axis_video_tready, low in every cycle aresetn is
    low: the slave answers nothing, and the core takes no beat, while in reset."""
    while True:
        await RisingEdge(dut.aclk)
        if not int(dut.aresetn.value):
            for name in ("s_axi_ctrl_bvalid", "s_axi_ctrl_rvalid", "s_axis_video_tready"):
                assert not int(getattr(dut, name).value), f"{name} is high during reset"


class FrameOrder:
    """frame_done against the dense stream: each frame's keypoint end beat (and with it
    IRQ_STATUS.frame_done and irq) is taken only once the frame's last dense beat has been
    taken. The frames' sizes in dense beats are queued as they are sent (a malformed frame is
    padded out to its full size); a reset forgets them."""

    def __init__(self, dut):
        self.dut = dut
        self.beats = deque()     # dense beats of each frame sent and not yet out
        self.forget()

    def forget(self):
        """A reset: the frames in the core are lost."""
        self.beats.clear()
        self.taken = 0           # dense beats of the oldest frame taken so far
        self.dense_done = 0
        self.ended = 0

    def sent(self, width, height):
        self.beats.append(width * height // LANES)

    async def run(self):
        dut = self.dut
        while True:
            await RisingEdge(dut.aclk)
            if not int(dut.aresetn.value):
                self.forget()
                continue
            if int(dut.m_axis_dense_tvalid.value) and int(dut.m_axis_dense_tready.value):
                self.taken += 1
                if self.beats and self.taken == self.beats[0]:
                    self.beats.popleft()
                    self.taken = 0
                    self.dense_done += 1
            if int(dut.m_axis_keypoints_tvalid.value) and int(dut.m_axis_keypoints_tready.value) \
                    and int(dut.m_axis_keypoints_tlast.value):
                self.ended += 1
                assert self.ended <= self.dense_done, (
                    f"frame {self.ended}'s keypoint end beat left with "
                    f"{self.beats[0] - self.taken if self.beats else '?'} of its dense beats "
                    "still in the core")


class Bench:
    """The core with its drivers and sinks, reset and clocked."""

    def __init__(self, dut, seed):
        self.dut = dut
        self.source = AxiStreamSource(AxiStreamBus.from_prefix(dut, "s_axis_video"), dut.aclk,
                                      dut.aresetn, reset_active_level=False)
        self.dense = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis_dense"), dut.aclk,
                                   dut.aresetn, reset_active_level=False)
        self.keypoints = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis_keypoints"),
                                       dut.aclk, dut.aresetn, reset_active_level=False)
        self.axil = AxiLiteMaster(AxiLiteBus.from_prefix(dut, "s_axi_ctrl"), dut.aclk,
                                  dut.aresetn, reset_active_level=False)
        self.source.set_pause_generator(pauses("s_axis_video idle", IDLE, seed))
        self.dense.set_pause_generator(pauses("m_axis_dense backpressure", STALL, seed + 1))
        self.keypoints.set_pause_generator(pauses("m_axis_keypoints backpressure", STALL,
                                                  seed + 2))

    async def _count_sofs(self):
        dut = self.dut
        while True:
            await RisingEdge(dut.aclk)
            if int(dut.aresetn.value) and int(dut.s_axis_video_tvalid.value) \
                    and int(dut.s_axis_video_tready.value) and int(dut.s_axis_video_tuser.value):
                self.sofs += 1

    async def sof_taken(self, count):
        """Wait until the core has taken ``count`` SOFs."""
        while self.sofs < count:
            await RisingEdge(self.dut.aclk)

    async def _count_valid(self):
        dut = self.dut
        while True:
            await RisingEdge(dut.aclk)
            if int(dut.aresetn.value):
                self.valid_cycles += int(dut.m_axis_dense_tvalid.value) \
                    | int(dut.m_axis_keypoints_tvalid.value)

    @classmethod
    async def start(cls, dut, seed=1):
        bench = cls(dut, seed)
        bench.sofs = 0
        bench.valid_cycles = 0      # cycles out of reset with either output valid
        bench.soft_resetting = False    # a write of CONTROL.soft_reset is under way
        bench.order = FrameOrder(dut)
        cocotb.start_soon(bench._count_sofs())
        cocotb.start_soon(bench._count_valid())
        cocotb.start_soon(bench.order.run())
        cocotb.start_soon(Clock(dut.aclk, 10, unit="ns").start())
        for prefix, has_tuser in (("m_axis_dense", True), ("m_axis_keypoints", False)):
            cocotb.start_soon(monitor(dut, prefix, has_tuser, bench))
        cocotb.start_soon(watch_slave_side(dut))
        await bench.reset(8)
        await ClockCycles(dut.aclk, 2)
        return bench

    async def reset(self, cycles):
        """aresetn low for ``cycles`` clock edges; the source's frames are dropped and what
        the sinks had received is forgotten, as a downstream reset with the core forgets it."""
        dut = self.dut
        await RisingEdge(dut.aclk)
        dut.aresetn.value = 0
        self.source.clear()
        await ClockCycles(dut.aclk, cycles)
        dut.aresetn.value = 1
        self.dense.clear()
        self.keypoints.clear()

    async def write(self, name, value, expect=AxiResp.OKAY):
        register = REGISTERS[name] if isinstance(name, str) else None
        address = register.offset if register else name
        answer = await self.axil.write(address, int(value).to_bytes(4, "little"))
        assert answer.resp == expect, f"write {value:#x} to {name}: {answer.resp!r}"

    async def read(self, name, expect=AxiResp.OKAY):
        address = REGISTERS[name].offset if isinstance(name, str) else name
        answer = await self.axil.read(address, 4)
        assert answer.resp == expect, f"read of {name}: {answer.resp!r}"
        return int.from_bytes(answer.data, "little")

    async def configure(self, threshold, width, height):
        for name, value in (("THRESHOLD", threshold), ("WIDTH", width), ("HEIGHT", height)):
            await self.write(name, value)

    async def configure_grid(self, cell_width, cell_height, per_cell):
        for name, value in (("GRID_CELL_WIDTH", cell_width), ("GRID_CELL_HEIGHT", cell_height),
                            ("GRID_PER_CELL", per_cell)):
            await self.write(name, value)

    def send(self, lines):
        """Queue a frame of ``lines`` (rows of pixels): one AXI4-Stream packet per line, TLAST
        at its end, TUSER on the frame's first beat."""
        self.order.sent(len(lines[0]), len(lines))
        for row, line in enumerate(lines):
            data = bytes(np.asarray(line, dtype=np.uint8))
            tuser = [int(row == 0 and index < LANES) for index in range(len(data))]
            self.source.send_nowait(AxiStreamFrame(data, tuser=tuser))

    async def receive(self, width, height):
        """The dense words (height x width) and the keypoint beats of one output frame."""
        words = []
        for row in range(height):
            line = await with_timeout(self.dense.recv(), TIMEOUT_US, "us")
            pixels = np.frombuffer(bytes(line.tdata), dtype="<u2")
            assert len(pixels) == width, f"line {row}: {len(pixels)} pixels, not {width}"
            sof = [line.tuser[index] for index in range(0, len(line.tuser), 2 * LANES)] \
                if isinstance(line.tuser, list) else [line.tuser] * (width // LANES)
            assert sof == [int(row == 0)] + [0] * (width // LANES - 1), f"line {row}: TUSER"
            words.append(pixels)
        listed = await with_timeout(self.keypoints.recv(), TIMEOUT_US, "us")
        size = keypoint_bits(CONFIG) // 8
        beats = [int.from_bytes(bytes(listed.tdata[index:index + size]), "little")
                 for index in range(0, len(listed.tdata), size)]
        return np.array(words, dtype=np.int64), beats


def check(words, beats, image, threshold, cap=0, cells=RESET_CELLS):
    """A frame's dense words and keypoint beats against the golden model, the keypoints those
    the grid keeps in a build with one (``cells``: the frame's GRID_CELL_WIDTH,
    GRID_CELL_HEIGHT and GRID_PER_CELL); returns the number of keypoints before the cap."""
    model = cornerpipe.corner_maps(image, spec.resolve_params(threshold, CONFIG.options),
                                   backend="reference")
    np.testing.assert_array_equal(words & 1, model.corner, "corner")
    np.testing.assert_array_equal((words >> 1) & 1, model.candidate, "candidate")
    np.testing.assert_array_equal(words >> SCORE_LSB, model.score, "score")
    assert words.max() < 1 << DENSE_WORD_BITS
    corners = model.corners()
    if GRID_MOST:
        cell_width, cell_height, per_cell = cells
        chosen = grid.select(corners, None, grid.resolve_grid(
            (cell_width, cell_height), threshold=threshold, per_cell=per_cell))
        corners = grid.gather(corners, None, chosen)
    kept = len(corners) if cap == 0 else min(cap, len(corners))
    *listed, end = beats
    assert end == kept, f"end beat counts {end}, expected {kept}"
    got = [(beat & 0xFFFF, (beat >> 16) & 0xFFFF, (beat >> 32) & 0xFFFF) for beat in listed]
    expected = list(zip(corners.x.tolist(), corners.y.tolist(), corners.score.tolist()))
    if CONFIG.harris:    # the Harris sums after the score, c signed
        got = [fields + _harris_sums(beat) for fields, beat in zip(got, listed)]
        sums = harris.sums(image, corners.x, corners.y)
        expected = [fields + tuple(int(value[index]) for value in sums)
                    for index, fields in enumerate(expected)]
    assert got == expected[:kept], f"keypoints {got} != {expected[:kept]}"
    height, width = image.shape
    TALLY.frames += 1
    TALLY.pixels += width * height
    TALLY.beats += width * height // LANES + len(beats)
    TALLY.keypoints += len(listed)
    TALLY.save()
    return len(corners)


def _harris_sums(beat):
    """(a, b, c) of a keypoint beat of a build with the Harris sums."""
    field_mask = (1 << HARRIS_FIELD_BITS) - 1
    a, b, c = ((beat >> (KEYPOINT_BITS + HARRIS_FIELD_BITS * index)) & field_mask
               for index in range(3))
    return a, b, c - (c >> (HARRIS_FIELD_BITS - 1) << HARRIS_FIELD_BITS)


async def back_to_back(bench, todo, cells=None):
    """Send the frames of ``todo`` ((image, threshold) pairs) back to back, each with its
    threshold and size, and its grid's cells (``cells``: one (GRID_CELL_WIDTH,
    GRID_CELL_HEIGHT, GRID_PER_CELL) per frame; None: those out of reset) set during the frame
    before, once its SOF is taken: the new values must wait for the next SOF. Checks every
    frame (:func:`check`); returns each one's number of keypoints."""
    cells = cells or [RESET_CELLS] * len(todo)

    async def set_up(index):
        image, threshold = todo[index]
        await bench.configure(threshold, image.shape[1], image.shape[0])
        if GRID_MOST:
            await bench.configure_grid(*cells[index])
    await set_up(0)
    await bench.write("CONTROL", 1)
    for image, _ in todo:
        bench.send(image)
    kept = []
    for index, (image, threshold) in enumerate(todo):
        await bench.sof_taken(index + 1)
        if index + 1 < len(todo):
            await set_up(index + 1)
        words, beats = await bench.receive(*image.shape[::-1])
        kept.append(check(words, beats, image, threshold, cells=cells[index]))
    return kept


def frames(seed):
    """Back-to-back frames for the build: real crops and made-up pictures of several sizes
    (multiples of the lanes, within the build's maximum), each at its own threshold."""
    rng = np.random.default_rng(seed)
    step = LANES
    least = max(7, 3 * LANES)
    least += -least % step
    sizes = [(CONFIG.max_width, CONFIG.max_height),
             (CONFIG.max_width - 2 * step, CONFIG.max_height - 3),
             (least, 7), (CONFIG.max_width, CONFIG.max_height)]
    names = ("camera", "brick", "astronaut")
    result = []
    for index, (width, height) in enumerate(sizes * 2):
        if index % 2:
            image = picture(width, height, int(rng.integers(1 << 30)),
                            kind=("squares", "noise", "blocks", "grid")[index // 2 % 4])
        else:
            whole = gray_image(names[index // 2 % len(names)])
            y, x = rng.integers(0, 512 - height), rng.integers(0, 512 - width)
            image = np.ascontiguousarray(whole[y:y + height, x:x + width])
        result.append((image, int(rng.integers(8, 40))))
    return result


@cocotb.test()
async def test_identity_and_bad_accesses(dut):
    """ID, CONFIG, MAX_WIDTH, MAX_HEIGHT read back the build; bad accesses answer SLVERR."""
    bench = await Bench.start(dut)
    assert await bench.read("ID") == MAGIC << 16 | VERSION
    assert await bench.read("CONFIG") == config_word(CONFIG)
    config = await bench.read("CONFIG")
    assert config & 0x1F == LANES and config >> 5 & 0x1F == CONFIG.options.arc_length
    assert await bench.read("MAX_WIDTH") == CONFIG.max_width
    assert await bench.read("MAX_HEIGHT") == CONFIG.max_height
    assert await bench.read("THRESHOLD") == REGISTERS["THRESHOLD"].reset
    for name in ("ID", "CONFIG", "MAX_WIDTH", "STATUS", "FRAMES", "ERRORS"):
        before = await bench.read(name)
        await bench.write(name, 0x1234, expect=AxiResp.SLVERR)
        assert await bench.read(name) == before
    mapped = {register.offset for register in REGISTERS.values()}
    for address in sorted({0x40, 0x4C, 0x80, 0xFC} - mapped):
        await bench.write(address, 1, expect=AxiResp.SLVERR)
        assert await bench.read(address, expect=AxiResp.SLVERR) == 0
    bad_widths = [CONFIG.max_width + LANES, 6, 0] + ([CONFIG.max_width - 1] if LANES > 1
                                                    else [])
    for width in bad_widths:
        await bench.write("WIDTH", width, expect=AxiResp.SLVERR)
    for height in (6, CONFIG.max_height + 1, 0):
        await bench.write("HEIGHT", height, expect=AxiResp.SLVERR)
    await bench.write("THRESHOLD", 256, expect=AxiResp.SLVERR)
    assert await bench.read("WIDTH") == CONFIG.max_width
    assert await bench.read("HEIGHT") == CONFIG.max_height
    assert await bench.read("THRESHOLD") == REGISTERS["THRESHOLD"].reset
    status = REGISTERS["STATUS"]
    assert await bench.read("STATUS") == 0
    await bench.write("CONTROL", 1)
    assert await bench.read("STATUS") == status.field("waiting_for_sof").mask
    # soft_reset pulses: it reads 0, and the configuration stays.
    await bench.write("THRESHOLD", 17)
    await bench.write("CONTROL", 0b11)
    assert await bench.read("CONTROL") == 1
    assert await bench.read("THRESHOLD") == 17


@cocotb.test()
async def test_back_to_back_frames(dut):
    """Frames one after another, with THRESHOLD, WIDTH and HEIGHT changed during each frame
    for the next: every pixel and keypoint equals the golden model; the interrupt follows
    IRQ_STATUS and IRQ_ENABLE."""
    bench = await Bench.start(dut, seed=SETTINGS["max_width"] + LANES)
    dut_irq = dut.irq
    frame_done = REGISTERS["IRQ_STATUS"].field("frame_done").mask
    await bench.write("IRQ_ENABLE", frame_done)
    todo = frames(seed=LANES)
    await back_to_back(bench, todo)
    await ClockCycles(dut.aclk, 4)
    assert await bench.read("FRAMES") == len(todo)
    assert await bench.read("ERRORS") == 0
    assert int(dut_irq.value) == 1
    assert await bench.read("IRQ_STATUS") & frame_done
    await bench.write("IRQ_STATUS", frame_done)
    assert await bench.read("IRQ_STATUS") == 0
    await ClockCycles(dut.aclk, 1)
    assert int(dut_irq.value) == 0


@cocotb.test()
async def test_keypoint_cap_and_malformed_frame(dut):
    """MAX_KEYPOINTS passes the first keypoints and counts the rest; a malformed frame is
    counted in ERRORS and raises its interrupt bit; the frame after it is right; a soft reset
    clears the counters only."""
    bench = await Bench.start(dut, seed=7)
    status = REGISTERS["IRQ_STATUS"]
    dropped, malformed = status.field("dropped").mask, status.field("malformed").mask
    frame_done = status.field("frame_done").mask
    await bench.write("IRQ_ENABLE", dropped | malformed)
    width, height = CONFIG.max_width, CONFIG.max_height
    image = picture(width, height, seed=11, kind="squares")
    threshold = 20
    await bench.configure(threshold, width, height)
    # The cap counts what the grid keeps: the smallest cells, that keep more than it passes.
    cells = (GRID_MIN_CELL_WIDTH, 1, GRID_MOST) if GRID_MOST else RESET_CELLS
    if GRID_MOST:
        await bench.configure_grid(*cells)
    await bench.write("MAX_KEYPOINTS", 3)
    await bench.write("CONTROL", 1)
    bench.send(image)
    words, beats = await bench.receive(width, height)
    corners = check(words, beats, image, threshold, cap=3, cells=cells)
    assert corners > 3, "the picture must have more corners than the cap"
    await ClockCycles(dut.aclk, 4)
    assert await bench.read("KEYPOINTS_DROPPED") == corners - 3
    assert await bench.read("LAST_COUNT") == corners
    # IRQ_STATUS records every event; IRQ_ENABLE picks those that raise irq.
    assert await bench.read("IRQ_STATUS") == frame_done | dropped
    assert int(dut.irq.value) == 1
    await bench.write("IRQ_STATUS", 0xFFFFFFFF, expect=AxiResp.SLVERR)
    assert await bench.read("IRQ_STATUS") == frame_done | dropped
    await bench.write("IRQ_STATUS", status.mask)
    await ClockCycles(dut.aclk, 1)
    assert int(dut.irq.value) == 0
    await bench.write("MAX_KEYPOINTS", 0)

    # A line a beat short: the core pads the frame out and counts it.
    short = [row if index != 2 else row[:-LANES] for index, row in enumerate(image)]
    bench.send(short)
    await bench.receive(width, height)
    await ClockCycles(dut.aclk, 4)
    assert await bench.read("ERRORS") == 1
    assert await bench.read("IRQ_STATUS") == frame_done | malformed
    assert int(dut.irq.value) == 1
    await bench.write("IRQ_STATUS", malformed)
    assert await bench.read("IRQ_STATUS") == frame_done
    await ClockCycles(dut.aclk, 1)
    assert int(dut.irq.value) == 0

    bench.send(image)
    words, beats = await bench.receive(width, height)
    check(words, beats, image, threshold, cells=cells)
    assert await bench.read("KEYPOINTS_DROPPED") == corners - 3

    # A soft reset clears the counters and keeps the configuration; the core works on.
    await bench.write("CONTROL", 0b11)
    for name in ("FRAMES", "ERRORS", "KEYPOINTS_DROPPED", "LAST_COUNT"):
        assert await bench.read(name) == 0, name
    assert await bench.read("THRESHOLD") == threshold
    assert await bench.read("CONTROL") == 1
    bench.send(image)
    words, beats = await bench.receive(width, height)
    check(words, beats, image, threshold, cells=cells)
    await ClockCycles(dut.aclk, 4)
    assert await bench.read("FRAMES") == 1


def hold(bench, dense=True):
    """Stall the keypoint reader, and the dense reader if ``dense``, until told otherwise."""
    for sink, stalled in ((bench.dense, dense), (bench.keypoints, True)):
        sink.set_pause_generator(None)
        sink.pause = stalled


async def hold_mid_frame(bench, image):
    """Send ``image`` and hold both outputs mid-frame: the keypoint reader stalls from the
    start, the dense reader once the first keypoint waits; returns once both have been held
    for a while."""
    dut = bench.dut
    hold(bench, dense=False)
    bench.send(image)
    while not int(dut.m_axis_keypoints_tvalid.value):
        await RisingEdge(dut.aclk)
    bench.dense.pause = True
    await ClockCycles(dut.aclk, 20)
    assert int(dut.m_axis_keypoints_tvalid.value), "the keypoint stream must be held"


async def release_and_check(bench, image, threshold):
    """After a reset: nothing of the interrupted frame leaves while the readers are ready, and
    the next frame (with its SOF) comes out right."""
    dut = bench.dut
    width = image.shape[1]
    bench.dense.pause = bench.keypoints.pause = False
    before = bench.valid_cycles
    await ClockCycles(dut.aclk, 4 * width)
    assert bench.valid_cycles == before, \
        f"{bench.valid_cycles - before} cycles of the interrupted frame's beats after the reset"
    assert bench.dense.empty() and bench.keypoints.empty()
    bench.dense.set_pause_generator(pauses("m_axis_dense backpressure", STALL, 5))
    bench.keypoints.set_pause_generator(pauses("m_axis_keypoints backpressure", STALL, 6))
    bench.send(image)
    words, beats = await bench.receive(*image.shape[::-1])
    check(words, beats, image, threshold)


@cocotb.test()
async def test_reset_mid_frame(dut):
    """aresetn mid-frame, both outputs held, for one edge and for several: every tvalid,
    BVALID, RVALID and s_axis_video_tready is low in every cycle of the reset (the monitors),
    no beat of the interrupted frame leaves after it, and the next frame is right."""
    bench = await Bench.start(dut, seed=3)
    width, height = CONFIG.max_width, CONFIG.max_height
    image = picture(width, height, seed=5, kind="squares")
    threshold = 20
    for edges in (1, 3):
        await bench.configure(threshold, width, height)
        await bench.write("CONTROL", 1)
        await hold_mid_frame(bench, image)
        await bench.reset(edges)
        await bench.configure(threshold, width, height)
        await bench.write("CONTROL", 1)
        await release_and_check(bench, image, threshold)


@cocotb.test()
async def test_soft_reset_mid_frame(dut):
    """CONTROL.soft_reset alone mid-frame keeps enable and the configuration; from the cycle
    after BVALID rises no output is valid and the input is not ready until the reset has
    been made; nothing of the interrupted frame leaves after it; the next frame is right."""
    bench = await Bench.start(dut, seed=4)
    width, height = CONFIG.max_width, CONFIG.max_height
    image = picture(width, height, seed=6, kind="blocks")
    threshold = 18
    await bench.configure(threshold, width, height)
    enable = REGISTERS["CONTROL"].field("enable").mask
    soft_reset = REGISTERS["CONTROL"].field("soft_reset").mask
    await bench.write("CONTROL", enable)
    # Hold the outputs from the start: the readers have taken no beat, so no packet of the
    # interrupted frame is open at them (docs/ip.md: a soft reset leaves open packets open).
    hold(bench)
    bench.send(image)
    while not int(dut.m_axis_dense_tvalid.value):
        await RisingEdge(dut.aclk)
    await ClockCycles(dut.aclk, 10)
    seen = []

    async def after_bvalid():
        while not int(dut.s_axi_ctrl_bvalid.value):
            await RisingEdge(dut.aclk)
        await RisingEdge(dut.aclk)
        for _ in range(2):
            seen.append([int(getattr(dut, name).value) for name in (
                "m_axis_dense_tvalid", "m_axis_keypoints_tvalid", "s_axis_video_tready")])
            await RisingEdge(dut.aclk)

    watcher = cocotb.start_soon(after_bvalid())
    bench.source.clear()
    bench.soft_resetting = True
    await bench.write("CONTROL", soft_reset)
    await watcher
    bench.soft_resetting = False
    bench.order.forget()
    # docs/ip.md: from the cycle after BVALID rises, no output is valid and the input is not
    # ready for two cycles (the stream side is reset at the first edge, and decides to take
    # beats again at the second).
    assert seen == [[0, 0, 0]] * 2, seen
    assert await bench.read("CONTROL") == enable, "soft_reset alone must keep enable"
    assert await bench.read("THRESHOLD") == threshold
    await release_and_check(bench, image, threshold)


@cocotb.test()
async def test_register_rules(dut):
    """The register rules of docs/ip.md, each as a driver meets it: a soft reset keeps enable;
    out-of-field bits answer SLVERR on every writable register (IRQ_STATUS too); MAX_KEYPOINTS
    at most what a frame holds; beats before any SOF count in ERRORS. (cocotbext-axi aligns
    every address it issues: test_axi_lite.py tries the unaligned ones.)"""
    bench = await Bench.start(dut, seed=9)
    control = REGISTERS["CONTROL"]
    enable, soft_reset = control.field("enable").mask, control.field("soft_reset").mask
    await bench.write("CONTROL", enable)
    await bench.write("CONTROL", soft_reset)
    assert await bench.read("CONTROL") == enable
    await bench.write("CONTROL", enable | soft_reset)
    assert await bench.read("CONTROL") == enable
    for name in ("CONTROL", "THRESHOLD", "WIDTH", "HEIGHT", "MAX_KEYPOINTS", "IRQ_ENABLE",
                 "IRQ_STATUS"):
        register = REGISTERS[name]
        before = await bench.read(name)
        outside = ~register.mask & 0xFFFFFFFF
        for value in (outside, 0xFFFFFFFF, 1 << (outside & -outside).bit_length() - 1):
            await bench.write(name, value, expect=AxiResp.SLVERR)
        assert await bench.read(name) == before, name
    most = CONFIG.max_width * CONFIG.max_height
    await bench.write("MAX_KEYPOINTS", most + 1, expect=AxiResp.SLVERR)
    await bench.write("MAX_KEYPOINTS", most)
    assert await bench.read("MAX_KEYPOINTS") == most
    await bench.write("MAX_KEYPOINTS", 0)
    # A line before any SOF: counted in ERRORS as a malformed frame (docs/ip.md lists it).
    bench.source.send_nowait(AxiStreamFrame(bytes(CONFIG.max_width)))
    await bench.source.wait()
    await ClockCycles(dut.aclk, 8)
    assert await bench.read("ERRORS") == 1


@cocotb.test()
async def test_grid_through_the_registers(dut):
    """The grid as a driver sets it up: CONFIG names it; GRID_CELL_WIDTH, GRID_CELL_HEIGHT and
    GRID_PER_CELL refuse values out of range and keep theirs; frames back to back, each with
    cells of its own set during the frame before (cells that divide neither side, one per
    cell and the build's most), give the golden selection beat for beat. A build without the
    grid has none of its registers."""
    bench = await Bench.start(dut, seed=13)
    most = REGISTERS["CONFIG"].field("grid_max_per_cell")
    assert (await bench.read("CONFIG")) & most.mask == GRID_MOST << most.lsb
    if not GRID_MOST:
        # Where a build with the grid has its registers.
        with_grid = ProcessorConfig.create(**{**SETTINGS, "grid_max_per_cell": 1})
        for register in grid_registers(with_grid):
            await bench.write(register.offset, 8, expect=AxiResp.SLVERR)
        return
    for name, value in (("GRID_CELL_WIDTH", GRID_MIN_CELL_WIDTH - 1),
                        ("GRID_CELL_WIDTH", CONFIG.max_width + 1), ("GRID_CELL_HEIGHT", 0),
                        ("GRID_CELL_HEIGHT", CONFIG.max_height + 1), ("GRID_PER_CELL", 0),
                        ("GRID_PER_CELL", GRID_MOST + 1)):
        await bench.write(name, value, expect=AxiResp.SLVERR)
    assert [await bench.read(name) for name in ("GRID_CELL_WIDTH", "GRID_CELL_HEIGHT",
                                                "GRID_PER_CELL")] == list(RESET_CELLS)
    # Frames of many corners (and ties: the grid pattern's), each with cells that thin them.
    todo = [(picture(32, 16, 1, kind="grid"), 8), (picture(28, 13, 1, kind="grid"), 8),
            (picture(32, 16, 1, kind="noise"), 8), (picture(24, 11, 3, kind="noise"), 8)]
    cells = [(11, 5, GRID_MOST), (GRID_MIN_CELL_WIDTH, 3, 1), (13, 7, GRID_MOST), RESET_CELLS]
    for index, ((image, threshold), kept) in enumerate(zip(todo, await back_to_back(
            bench, todo, cells))):
        everything = cornerpipe.corner_maps(image, spec.resolve_params(threshold, CONFIG.options),
                                            backend="reference").corners()
        assert 0 < kept < len(everything), (index, kept, len(everything))
