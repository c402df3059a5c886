"""The IP core in Verilator as a driver sees it (cornerpipe.sim.ip_core): frames of several
sizes and thresholds back to back through its registers and streams, with gaps and stalls,
give the golden model's corners on the keypoint stream, and its registers count them."""

import numpy as np
import pytest

import cornerpipe
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.sim.ip_core import run_ip, video_beats
from cornerpipe.spec import ParameterError
from cornerpipe.tools import ToolError
from pictures import picture

pytestmark = pytest.mark.verilator

#: The build `cornerpipe track --backend ip` makes for its built-in 640 x 480 path, shared.
CONFIG = ProcessorConfig.create(max_width=640, max_height=480, preset="opencv")


def test_frames_back_to_back_with_stalls_give_the_model_s_corners():
    frames = [(picture(48, 20, 1), 20), (picture(24, 11, 2), 10, 5), (picture(64, 9, 3), 40)]
    results = run_ip(CONFIG, frames, stalls=0.3, seed=7)
    assert len(results) == 3
    dropped = 0
    for number, ((image, threshold, *cap), result) in enumerate(zip(frames, results)):
        corners = cornerpipe.detect(image, threshold, preset="opencv")
        expected = np.column_stack([corners.x, corners.y, corners.score])
        sent = expected[:cap[0]] if cap else expected
        np.testing.assert_array_equal(result.keypoints, sent)
        assert result.end_count == len(sent)
        assert result.registers["LAST_COUNT"] == len(corners)
        dropped += len(corners) - len(sent)
        assert result.registers["KEYPOINTS_DROPPED"] == dropped   # since reset
        assert result.registers["FRAMES"] == number + 1 and result.registers["ERRORS"] == 0
        assert result.registers["IRQ_STATUS"] & 1   # frame_done, acknowledged after
    assert all(len(result.keypoints) >= 3 for result in results) and dropped > 0


def test_the_video_beats_carry_start_of_frame_and_end_of_line():
    image = np.arange(8 * 7, dtype=np.uint8).reshape(7, 8)
    beats = video_beats(image, 4)
    assert beats.shape == (14, 2)
    assert beats[0, 0] == 0x03020100 and beats[1, 0] == 0x07060504
    assert beats[:, 1].tolist() == [1, 2] + [0, 2] * 6


def test_what_the_core_refuses_is_refused_in_one_line():
    with pytest.raises(ParameterError, match="width"):
        run_ip(CONFIG, [(picture(642, 9, 1), 20)])
    # MAX_KEYPOINTS above a keypoint per pixel of the largest frame: SLVERR from the core.
    with pytest.raises(ToolError, match="the write of MAX_KEYPOINTS with SLVERR"):
        run_ip(CONFIG, [(picture(24, 9, 1), 20, 640 * 480 + 1)])
