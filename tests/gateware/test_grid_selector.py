"""The grid on the keypoint list (gateware/stages/grid.py) in Amaranth's simulator against the
golden selection, beat for beat: :func:`cornerpipe.grid.select` on the golden model's corners,
for cells that divide the frame and cells that do not, K = 1 and the build's maximum, at 1 and 4
lanes, with gaps and stalls; frames with different grid settings back to back in one run."""

import numpy as np
import pytest

import cornerpipe
from cornerpipe import grid
from cornerpipe.gateware import FastProcessor, ProcessorConfig
from cornerpipe.gateware.geometry import GRID_MIN_CELL_WIDTH
from cornerpipe.gateware.layouts import keypoint_layout
from cornerpipe.gateware.stages.grid import CellIndex, GridSelector, cell_layout
from cornerpipe.sim.amaranth import StreamSink, StreamSource, pauses, run_bench, stall_rule
from cornerpipe.sim.codec import (
    decode,
    decode_keypoints,
    encode,
    frame_beats,
    split_keypoint_frames,
)
from pictures import pattern
from real_images import photo_crop
from support import only_error, run
from unused_elaboratables import attributes, construction_error

pytestmark = pytest.mark.amaranth_sim

MAX_PER_CELL = 3
STALLS = 0.3


def frames(lanes):
    """(picture, threshold, (cell width, cell height, K)) on crops of two photos, 32 x 24 and
    48 x 20: cells that divide neither side with the maximum K, cells that divide the frame with
    K = 1, and cells as high as the frame and as narrow as the grid takes, its memory's every
    word used (at 1 lane), or dividing one side (at 4)."""
    first = np.ascontiguousarray(photo_crop("gravel")[0:24, 0:32])
    second = np.ascontiguousarray(photo_crop("coffee-bottom-left")[40:60, 0:48])
    if lanes == 4:
        return [(second, 10, (20, 9, MAX_PER_CELL)), (first, 10, (16, 12, 1)),
                (first, 10, (10, 10, 2))]
    return [(second, 10, (13, 7, MAX_PER_CELL)), (first, 10, (16, 10, 1)),
            (second, 10, (GRID_MIN_CELL_WIDTH, 20, 2))]


def run_grid(lanes, seed, stalls=STALLS, grid_max_per_cell=MAX_PER_CELL, frames_of=None,
             reader_stalls=None):
    config = ProcessorConfig.create(max_width=48, max_height=24, lanes=lanes,
                                    grid_max_per_cell=grid_max_per_cell)
    processor = FastProcessor(config)
    beats, settings_at = [], {}
    for image, threshold, cells in (frames(lanes) if frames_of is None else frames_of):
        settings_at[len(beats)] = (threshold, image.shape[1], image.shape[0], *cells)
        beats += frame_beats(image, lanes)
    inputs = (processor.threshold, processor.width, processor.height,
              *((processor.cell_width, processor.cell_height, processor.per_cell)
                if grid_max_per_cell else ()))

    def before(ctx, index):
        if index not in settings_at:
            return False
        for signal, value in zip(inputs, settings_at[index]):
            ctx.set(signal, value)
        return True

    source = StreamSource(processor.i, beats, pause=pauses(stalls, seed), before=before,
                          seed=seed)
    sink = StreamSink(processor.o, pause=pauses(stalls, seed + 1), after=source,
                      count=len(beats))
    listing = StreamSink(processor.keypoints, after=source,
                         pause=pauses(stalls if reader_stalls is None else reader_stalls,
                                      seed + 2),
                         count=len(settings_at),
                         last=processor.keypoints.payload.shape()["end"].offset)
    run = run_bench(processor, source, sink, keypoints=listing, errors=processor.errors)
    assert run.errors == 0
    return config, run


@pytest.mark.parametrize("lanes", [1, 4])
def test_grid_matches_the_golden_selection(lanes):
    config, run = run_grid(lanes, seed=lanes)
    listed = split_keypoint_frames(run.keypoints, config)
    assert len(listed) == len(frames(lanes))
    capped = 0
    for words, (image, threshold, (width, height, per_cell)) in zip(listed, frames(lanes)):
        model = cornerpipe.corner_maps(image, threshold, backend="reference")
        main = model.corners()
        cells = grid.resolve_grid((width, height), threshold=threshold, per_cell=per_cell)
        expected = main[grid.select(main, None, cells)]
        got = decode_keypoints(words, image.shape, config, model.params)
        assert list(zip(got.x, got.y, got.score)) == \
            list(zip(expected.x, expected.y, expected.score))
        capped += len(expected) < len(main)
    # Every frame's grid drops some corners: the selection is under test, not a pass-through.
    assert capped == len(listed)


def test_the_grid_adds_no_stall_at_full_rate():
    """With no gaps and no stalls, a frame's dense beats leave on the same cycles as from the
    processor without a grid: the selector never holds the keypoint list back so long that the
    pipeline waits."""
    first = frames(4)[:1]
    _, with_grid = run_grid(4, seed=0, stalls=0.0, frames_of=first)
    _, without = run_grid(4, seed=0, stalls=0.0, grid_max_per_cell=0, frames_of=first)
    assert with_grid.delivered == without.delivered
    assert len(with_grid.keypoints) < len(without.keypoints)


def test_small_frames_behind_a_slow_reader():
    """Frames back to back, each with its own cells, while the keypoint reader stalls on most
    cycles: frames without corners pass the keypoint list while the grid still sends the
    first frame, so later SOFs wait for room in the settings queue (without that wait, the
    queue drops a frame's settings and a later frame is cut by another's cells), and every
    frame still gets its own selection."""
    rng = np.random.default_rng(2)
    # Frames without corners pass the keypoint list while the grid still sends the first one.
    flat = np.zeros((7, 16), dtype=np.uint8)
    noise = pattern("noise", 16, 7, rng)
    small = [(frames(1)[0][0], 10, (8, 3, 2)), (flat, 20, (16, 7, 1)), (flat, 20, (8, 1, 1)),
             (noise, 5, (16, 7, 1)), (noise, 5, (12, 7, 2)), (noise, 5, (9, 7, 1))]
    config, run = run_grid(1, seed=3, stalls=0.0, frames_of=small, reader_stalls=0.97)
    listed = split_keypoint_frames(run.keypoints, config)
    assert len(listed) == len(small)
    for words, (image, threshold, (width, height, per_cell)) in zip(listed, small):
        model = cornerpipe.corner_maps(image, threshold, backend="reference")
        main = model.corners()
        expected = main[grid.select(main, None, grid.resolve_grid(
            (width, height), threshold=threshold, per_cell=per_cell))]
        got = decode_keypoints(words, image.shape, config, model.params)
        assert list(zip(got.x, got.y)) == list(zip(expected.x, expected.y))


def test_default_processor_has_no_grid():
    (members,) = attributes(FastProcessor, ["signature"], max_width=32, max_height=16)
    assert not {"cell_width", "cell_height", "per_cell"} & set(members.members)


@pytest.mark.parametrize(("value", "message"), [
    (-1, "grid_max_per_cell must be"), (17, "grid_max_per_cell must be"),
])
def test_grid_max_per_cell_is_checked(value, message):
    with pytest.raises(ValueError, match=message):
        ProcessorConfig.create(max_width=32, max_height=16, grid_max_per_cell=value)


def test_grid_needs_the_keypoint_list():
    with pytest.raises(ValueError, match="grid_max_per_cell needs keypoints=True"):
        ProcessorConfig.create(max_width=32, max_height=16, grid_max_per_cell=2,
                               keypoints=False)


def test_selector_rank_is_a_field():
    layout = cell_layout(keypoint_layout("sad", max_width=32, max_height=16), max_width=32,
                         max_height=16)
    kind, message = construction_error(GridSelector, layout=layout, rank="harris",
                                       max_per_cell=2, max_columns=4)
    assert kind is ValueError and message.startswith(
        "rank must be a field of the keypoint beat (x, y, score, count, end, column, row), "
        "not 'harris'")


@pytest.mark.parametrize("stalls", [0.0, STALLS])
def test_cell_index_divides_by_the_cell_size(stalls):
    """CellIndex alone: each beat leaves with x // cell_width and y // cell_height, its fields
    unchanged, ``latency`` cycles after it went in when nothing stalls; the stall rule holds."""
    layout = keypoint_layout("sad", max_width=48, max_height=24)
    dut = CellIndex(layout, max_width=48, max_height=24)
    rng = np.random.default_rng(5)
    sent = [{"x": int(rng.integers(48)), "y": int(rng.integers(24)),
             "score": int(rng.integers(1 << 12)), "count": int(rng.integers(100)),
             "end": int(rng.integers(2))} for _ in range(40)]
    sent[:3] = [{**sent[0], "x": 47, "y": 23}, {**sent[1], "x": 0, "y": 0},
                {**sent[2], "x": 6, "y": 5}]

    def before(ctx, index):
        if index == 0:
            ctx.set(dut.cell_width, 7)
            ctx.set(dut.cell_height, 5)
        return False

    source = StreamSource(dut.i, [encode(layout, beat) for beat in sent],
                          pause=pauses(stalls, 1), before=before, seed=1)
    sink = StreamSink(dut.o, pause=pauses(stalls, 2), after=source, count=len(sent))
    run = run_bench(dut, source, sink, checks=[stall_rule(dut)])
    got = [decode(dut.o.payload.shape(), word) for word in run.outputs]
    assert got == [{**beat, "column": beat["x"] // 7, "row": beat["y"] // 5} for beat in sent]
    if not stalls:
        assert {out - into for into, out in zip(run.accepted, run.delivered)} == {dut.latency}
        assert dut.latency == 6       # the bits of 47


def test_verilog_with_a_grid(capsys, tmp_path):
    """``cornerpipe verilog --grid-max-per-cell M`` writes the processor with the grid's
    inputs; a value out of range is one error line that names the option's parameter."""
    target = tmp_path / "grid.v"
    status, _, _ = run(capsys, "verilog", "--max-width", 32, "--max-height", 16,
                       "--grid-max-per-cell", 2, "-o", target)
    assert status == 0
    text = target.read_text()
    assert all(f"input [{bits}:0] {name}" in text
               for name, bits in (("cell_width", 5), ("cell_height", 4), ("per_cell", 1)))
    status, _, err = run(capsys, "verilog", "--grid-max-per-cell", 17, "-o", target)
    assert status != 0
    assert only_error(err) == "--grid-max-per-cell must be an integer in 0..16, not 17"
