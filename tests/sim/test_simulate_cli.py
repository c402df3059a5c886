"""``cornerpipe simulate`` and ``cornerpipe verilog``: summaries, files, one-line errors."""

import re

import numpy as np
import pytest

import cornerpipe
from cornerpipe.gateware import FastProcessor, ProcessorConfig
from pictures import picture
from support import ERROR, run, run_process, save
from unused_elaboratables import attributes, never_elaborated

pytestmark = pytest.mark.verilator

MATCHES = "matches the golden model on every pixel"


@pytest.fixture
def small(tmp_path):
    """A 22 x 14 PNG and its pixels."""
    pixels = picture(22, 14, seed=1)
    return save(tmp_path / "small.png", pixels), pixels


def expected_summary(pixels, threshold=35, **options):
    corners = cornerpipe.detect(pixels, threshold, **options)
    height, width = pixels.shape
    return f"{width} x {height}", f": {len(corners)} corners, "


@pytest.mark.parametrize("simulator", [None, "amaranth"])
def test_simulate_with_stalls_matches(capsys, small, simulator):
    """``cornerpipe simulate IMAGE --stalls 0.3``, with the default simulator and Amaranth's."""
    path, pixels = small
    argv = ["simulate", path, "--stalls", "0.3", "-t", "20"]
    if simulator is not None:
        argv += ["--simulator", simulator]
    status, out, err = run(capsys, *argv)
    assert status == 0, err
    [line] = out.splitlines()
    size, count = expected_summary(pixels, 20)
    assert line.startswith(f"{path}: {size}, ")
    assert count in line and MATCHES in line
    assert not [message for message in err if message.startswith(ERROR)]


def test_simulate_reports_cycles_per_frame(capsys, small):
    """With no stalls the summary's cycle count is the processor's W*H + lag*W + lag +
    latency, and the corner count is the model's for the chosen preset."""
    path, pixels = small
    status, out, _ = run(capsys, "simulate", path, "--simulator", "amaranth", "--preset",
                         "opencv", "-t", "25", "--clock-mhz", "100")
    [line] = out.splitlines()
    assert status == 0
    size, count = expected_summary(pixels, 25, preset="opencv")
    assert count in line and MATCHES in line
    lag, latency = attributes(FastProcessor, ["lag", "latency"], max_width=32, preset="opencv")
    cycles = 22 * 14 + lag * 22 + lag + latency
    assert f"{cycles} cycles per frame ({100e6 / cycles:.0f} frames/s at 100 MHz)" in line
    assert "max_width 32" in line


@pytest.mark.parametrize("value", ["1.5", "1", "-0.1", "abc", "nan"])
def test_bad_stalls_is_one_error_line(capsys, small, value):
    status, out, err = run(capsys, "simulate", small[0], "--stalls", value,
                           "--simulator", "amaranth")
    assert status == 2
    assert out == ""
    [line] = err
    assert line.startswith(ERROR) and "--stalls" in line and repr(value) in line


def test_bad_files_are_one_line_each_and_the_others_are_processed(capsys, tmp_path, small):
    path, pixels = small
    missing = tmp_path / "missing.png"
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    tiny = save(tmp_path / "tiny.png", np.zeros((5, 5), dtype=np.uint8))
    deep = save(tmp_path / "deep.png", np.full((12, 12), 1000, dtype=np.uint16))
    status, out, err = run(capsys, "simulate", missing, text, path, tiny, deep,
                           "--simulator", "amaranth", "--stalls", "0.3")
    assert status == 2   # missing.png names no image
    errors = [line for line in err if line.startswith(ERROR)]
    assert len(errors) == len(err) == 4
    for bad, line in zip((missing, text, tiny, deep), errors):
        assert str(bad) in line
    [line] = out.splitlines()
    assert line.startswith(f"{path}: 22 x 14") and MATCHES in line


def test_image_wider_than_max_width_is_skipped(capsys, tmp_path, small):
    path, _ = small
    wide = save(tmp_path / "wide.png", picture(40, 9, seed=2))
    status, out, err = run(capsys, "simulate", wide, path, "--max-width", "32",
                           "--simulator", "amaranth")
    assert status == 1
    assert err == [f"{ERROR}{wide}: the image is 40 pixels wide, more than --max-width 32"]
    [line] = out.splitlines()
    assert line.startswith(f"{path}: 22 x 14") and "max_width 32" in line and MATCHES in line


@pytest.mark.parametrize("argv, message", [
    (["--max-width", "3"], "--max-width must be an integer of at least 7, not 3"),
    (["--max-width", "0"], "argument --max-width: expected a positive integer, not '0'"),
    (["--preset", "fast"], "--preset must be one of kraft2008, opencv, not 'fast'"),
    (["--simulator", "icarus"], "argument --simulator: invalid choice: 'icarus'"),
])
def test_bad_simulate_option_is_one_error_line(capsys, small, argv, message):
    status, out, err = run(capsys, "simulate", small[0], *argv)
    assert status == 2 and out == ""
    [line] = err
    assert line.startswith(ERROR + message)


def verilog_ports(text, module):
    """{name: (direction, width)} of ``module``'s ports in Amaranth's Verilog output."""
    body = text[text.index(f"module {module}("):]
    body = body[:body.index("endmodule")]
    return {name: (direction, int(high) + 1 if high else 1)
            for direction, high, name in
            re.findall(r"^\s*(input|output)\s+(?:\[(\d+):0\]\s+)?(\w+)\s*;", body, re.M)}


@pytest.mark.parametrize("preset, score_bits", [("kraft2008", 12), ("opencv", 8)])
def test_verilog(capsys, tmp_path, preset, score_bits):
    target = tmp_path / "out" / "fast.v"
    status, out, err = run(capsys, "verilog", "--max-width", "64", "--preset", preset,
                           "-o", target)
    assert status == 0, err
    assert not [line for line in err if line.startswith(ERROR)]
    ports = verilog_ports(target.read_text(), "cornerpipe_fast")
    assert {name: direction for name, (direction, _) in ports.items()} == {
        "clk": "input", "rst": "input",
        "i__valid": "input", "i__ready": "output", "i__payload": "input",
        "o__valid": "output", "o__ready": "input", "o__payload": "output",
        "threshold": "input", "width": "input", "height": "input", "errors": "output",
        "keypoints__valid": "output", "keypoints__ready": "input",
        "keypoints__payload": "output",
    }
    assert ports["i__payload"][1] == 8 + 2                 # pixel, SOF, EOL
    assert ports["o__payload"][1] == 4 + score_bits         # corner, candidate, SOF, EOL
    assert ports["threshold"][1] == 8
    assert ports["width"][1] == 7                            # holds 64
    # x 6, y 12 (max_height 4096), score, count 19 (up to 64 x 4096), end
    assert ports["keypoints__payload"][1] == 6 + 12 + score_bits + 19 + 1


def test_verilog_lanes_and_no_keypoints(capsys, tmp_path):
    """--lanes widens the payloads; --no-keypoints leaves the paper's interface."""
    target = tmp_path / "fast.v"
    status, out, err = run(capsys, "verilog", "--max-width", "64", "--lanes", "4",
                           "--no-keypoints", "-o", target)
    assert status == 0, err
    assert "4 pixel(s) per clock" in err[-1]
    ports = verilog_ports(target.read_text(), "cornerpipe_fast")
    assert not [name for name in ports if name.startswith("keypoints")]
    assert ports["i__payload"][1] == 4 * 8 + 2
    assert ports["o__payload"][1] == 4 * (4 + 12)


@pytest.mark.parametrize("max_width, blocks", [(512, 3 + 3), (16, 0)])
def test_verilog_ecp5_block_rams(capsys, tmp_path, max_width, blocks):
    """--ecp5-block-rams instantiates the line buffers as DP16KD blocks, 18 bits wide, with
    port B's output register: 48 bits of window lines and 52 of NMS lines, 3 blocks each.
    Lines short enough for LUT RAM stay inferred memories, as the configuration's
    ``dp16kd_blocks`` says (which picks the simulator that counts a design's cycles)."""
    config = ProcessorConfig.create(max_width=max_width, keypoints=False, registered_rams=True,
                                    ecp5_block_rams=True)
    assert config.dp16kd_blocks == (blocks > 0)
    target = tmp_path / "fast.v"
    status, out, err = run(capsys, "verilog", "--max-width", str(max_width), "--no-keypoints",
                           "--ecp5-block-rams", "-o", target)
    assert status == 0, err
    text = target.read_text()
    instances = re.findall(r"^\s*DP16KD\s+#\((.*?)\)\s*\w+\s*\(", text, re.M | re.S)
    assert len(instances) == blocks
    for parameters in instances:
        assert re.search(r'\.REGMODE_B\("OUTREG"\)', parameters)
        assert re.search(r"\.DATA_WIDTH_B\(32'd18\)", parameters)


@pytest.mark.parametrize("argv, message", [
    (["--max-width", "3"], "--max-width must be an integer of at least 7, not 3"),
    (["--max-height", "6"], "--max-height must be an integer of at least 7, not 6"),
    (["--max-width", "-5"], "argument --max-width: expected a positive integer, not '-5'"),
    (["--lanes", "3"], "argument --lanes: invalid choice: 3 (choose from 1, 2, 4, 8, 16)"),
    (["--lanes", "8", "--max-width", "60"],
     "--max-width must be a multiple of --lanes (8), not 60"),
    (["--nms", "4"], "--nms must be one of 0, 3, 5, not 4"),
])
def test_bad_verilog_option_is_one_error_line(capsys, tmp_path, argv, message):
    target = tmp_path / "fast.v"
    with never_elaborated():  # the processor whose constructor fails
        status, out, err = run(capsys, "verilog", *argv, "-o", target)
    assert status == 2 and out == ""
    assert err == [ERROR + message]
    assert not target.exists()


def test_subprocess_exit_status(tmp_path, small):
    """The real command: exit 0 on a match, 2 with one line and no traceback on bad input."""
    path, _ = small
    command = ["simulate", path, "--simulator", "amaranth", "--stalls", "0.3"]
    good = run_process(*command, timeout=300)
    assert good.returncode == 0, good.stderr
    assert MATCHES in good.stdout
    bad = run_process(*command[:-1], "2", timeout=300)
    assert bad.returncode == 2
    assert bad.stdout == ""
    assert bad.stderr.count("\n") == 1 and bad.stderr.startswith(ERROR)
    assert "Traceback" not in bad.stderr


def test_broken_stream_contract_is_one_line_and_the_other_images_go_on(capsys, tmp_path, small,
                                                                     monkeypatch):
    """A processor that breaks the stream contract (here: a decoder that says so for the first
    image) fails that image with one line, exit 1, and the next image is still simulated."""
    import cornerpipe.sim.codec
    from cornerpipe.sim import HardwareError

    real = cornerpipe.sim.codec.decode_frame
    calls = []

    def decode_frame(outputs, shape, params, lanes=1):
        calls.append(shape)
        if len(calls) == 1:
            raise HardwareError("expected 308 output beats, got 307")
        return real(outputs, shape, params, lanes)

    monkeypatch.setattr(cornerpipe.sim.codec, "decode_frame", decode_frame)
    other = save(tmp_path / "other.png", picture(24, 16, seed=2))
    status, out, err = run(capsys, "simulate", small[0], other)
    assert status == 1
    errors = [line for line in err if line.startswith(ERROR)]
    assert errors == [f"{ERROR}{small[0]}: the processor broke the stream contract: "
                      "expected 308 output beats, got 307"]
    assert not any("Traceback" in line for line in err)
    lines = out.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{other}: 24 x 16") and MATCHES in lines[0]


@pytest.mark.parametrize("simulator", ["verilator", "amaranth"])
def test_vcd_into_a_folder_not_there_yet(capsys, tmp_path, simulator):
    """Both simulators write the waveform, into a folder made for it."""
    image = save(tmp_path / "tiny.png", picture(12, 9, seed=4))
    vcd = tmp_path / "waves" / "tiny.vcd"   # its folder's folder must exist
    status, out, err = run(capsys, "simulate", image, "--simulator", simulator, "--vcd", vcd)
    assert status == 0, err
    first = out.splitlines()[0]
    assert MATCHES in first and f"in {simulator}" in first
    assert "$enddefinitions" in vcd.read_text()
