"""The processor with a prefilter stage (docs/spec.md, "Prefilter") against the golden model,
bit for bit, in Amaranth's simulator with gaps and stalls, at 1 and 4 lanes."""

import numpy as np
import pytest

import cornerpipe
from cornerpipe.gateware import FastProcessor, ProcessorConfig
from cornerpipe.gateware.stages.prefilter import Prefilter
from cornerpipe.sim.amaranth import run_amaranth
from cornerpipe.sim.codec import frame_beats
from oracles import check_frame
from pictures import pattern
from support import only_error, run, save

pytestmark = pytest.mark.amaranth_sim

#: (prefilter, preset, lanes, frames as (kind, width, height, threshold)), each run with
#: stalls on 35 % of the cycles: two frames back to back of different sizes and thresholds.
RUNS = {
    "gauss3-kraft2008-1-lane": ("gauss3", "kraft2008", 1,
                                [("grid", 24, 16, 8), ("checker", 16, 12, 4)]),
    "gauss5-opencv-4-lanes": ("gauss5", "opencv", 4,
                              [("blocks", 32, 20, 12), ("noise", 24, 12, 4)]),
}


@pytest.mark.parametrize("name", RUNS)
def test_frames_match_the_model(name):
    prefilter, preset, lanes, kinds = RUNS[name]
    frames = [(pattern(kind, width, height, np.random.default_rng(3)), threshold)
              for kind, width, height, threshold in kinds]
    options = dict(preset=preset, prefilter=prefilter)
    processor = FastProcessor(max_width=32, max_height=24, lanes=lanes, **options)
    beats, settings_at = [], {}
    for image, threshold in frames:
        settings_at[len(beats)] = (threshold, image.shape[1], image.shape[0])
        beats += frame_beats(image, lanes)
    run = run_amaranth(processor, beats, settings_at, stalls=0.35, seed=1)
    assert run.errors == 0 and len(run.outputs) == len(beats)
    start = 0
    for image, threshold in frames:
        model = check_frame(run.outputs[start:start + image.size // lanes], image, threshold,
                            options, lanes)
        start += image.size // lanes
        # Not vacuous: corners, and other ones than without the prefilter.
        plain = cornerpipe.corner_maps(image, threshold, preset=preset, backend="reference")
        assert model.corner.sum() >= 5 and (model.corner != plain.corner).any()


@pytest.mark.parametrize("lanes", [1, 4])
def test_the_prefilter_adds_its_lines_and_latency(lanes):
    """The prefilter's radius in lines and beats (2 lines and 2 pixels for gauss5), and its
    latency, go into the frame's cycles; at 1 lane a flat frame (no corners) takes exactly
    cycles_per_frame in the simulator."""
    plain = ProcessorConfig.create(max_width=16, max_height=16, lanes=lanes, keypoints=False)
    config = ProcessorConfig.create(max_width=16, max_height=16, lanes=lanes,
                                    prefilter="gauss5", keypoints=False)
    assert config.lag == plain.lag + 2
    assert config.lag_beats == plain.lag_beats + {1: 2, 4: 1}[lanes]
    assert config.latency == plain.latency + Prefilter.latency_for(
        name="gauss5", max_width=16, lanes=lanes) == plain.latency + 3
    if lanes == 1:
        image = np.full((9, 16), 90, dtype=np.uint8)
        run = run_amaranth(FastProcessor(config), frame_beats(image), {0: (10, 16, 9)},
                           expected=image.size)
        assert run.cycles == config.cycles_per_frame(16, 9)


def test_the_ip_core_and_synthesis_carry_it():
    """The IP core's CONFIG says the prefilter in [17:16] (0 without one, as before), and a
    synthesis design builds the processor with it."""
    from cornerpipe.gateware.axi.registers import config_word
    from cornerpipe.synth.sweeps import Design

    assert config_word(ProcessorConfig.create()) >> 16 == 0
    for code, name in enumerate(cornerpipe.spec.PREFILTERS, start=1):
        assert config_word(ProcessorConfig.create(prefilter=name)) >> 16 == code
    _, config, _, _ = Design("ice40-hx8k", max_width=64, prefilter="gauss5").resolved()
    assert config.options.prefilter == "gauss5"


def test_a_prefilter_the_processor_does_not_have():
    with pytest.raises(cornerpipe.spec.ParameterError, match="^prefilter must be one of None, "
                                                            "gauss3, gauss5, not 'gauss7'$"):
        ProcessorConfig.create(prefilter="gauss7")


def test_the_command_line(capsys, tmp_path):
    """cornerpipe verilog and simulate take --prefilter; a board refuses it in one line."""
    status, out, err = run(capsys, "verilog", "--prefilter", "gauss3", "--max-width", "16",
                           "-o", "-")
    assert status == 0 and "module \\cornerpipe_fast.prefilter " in out
    assert err[-1].endswith("prefilter gauss3")
    path = save(tmp_path / "frame.png", pattern("checker", 16, 12, np.random.default_rng(3)))
    status, out, err = run(capsys, "simulate", path, "--prefilter", "gauss3", "-t", "4",
                           "--simulator", "amaranth")
    assert status == 0, err
    assert "prefilter gauss3: 6 corners" in out
    assert "matches the golden model on every pixel, and so does its keypoint list" in out
    status, _, err = run(capsys, "board", "build", "--board", "icebreaker", "--prefilter",
                         "gauss3", "--output", tmp_path / "board")
    assert status == 2 and only_error(err).startswith("--prefilter must be None on a board")
