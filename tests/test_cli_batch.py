"""The command line as people really use it (issue 15): whole folders, globs, standard input,
every frame of animated pictures and videos, results written as they come so an interrupt
loses nothing, all cores, a Dask cluster, progress and quiet, and every case the issue named
ending in one line instead of a traceback."""

import csv
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import cornerpipe
import warm_up
from cornerpipe.cli import runner
from pictures import picture
from support import ERROR, SOURCE, only_error, process, run, save


def detect(pixels, threshold=35, **options):
    return cornerpipe.detect(pixels, threshold, **options)


def json_images(path):
    document = json.loads(Path(path).read_text())
    assert document["schema"] == 1
    return document["images"]


def jsonl_images(path):
    return [json.loads(line) for line in Path(path).read_text().splitlines()]


def folder_of_pictures(folder, count, size=24):
    """``count`` small PNGs in ``folder`` (name order = creation order), and their pixels."""
    folder.mkdir(parents=True, exist_ok=True)
    variants = [picture(size, size, seed) for seed in range(8)]
    for index in range(count):
        save(folder / f"img{index:04d}.png", variants[index % len(variants)])
    return [variants[index % len(variants)] for index in range(count)]


# --- inputs: folders, globs, standard input, frames, EXIF, 16 bits ------------------------------

def test_a_folder_gives_its_pictures_in_name_order_and_recursive_its_subfolders(capsys,
                                                                                  tmp_path):
    top = folder_of_pictures(tmp_path / "set", 3)
    deep = folder_of_pictures(tmp_path / "set" / "sub", 2)
    (tmp_path / "set" / "notes.txt").write_text("not a picture\n")
    status, out, err = run(capsys, "detect", tmp_path / "set", "--jsonl", tmp_path / "flat.jsonl")
    assert status == 0, err
    records = jsonl_images(tmp_path / "flat.jsonl")
    assert [r["image"] for r in records] == [str(tmp_path / "set" / f"img{k:04d}.png")
                                             for k in range(3)]
    assert [r["corners"] for r in records] == [detect(p).to_dict()["corners"] for p in top]
    status, _, err = run(capsys, "detect", "--recursive", tmp_path / "set", "--jsonl",
                         tmp_path / "deep.jsonl")
    assert status == 0, err
    names = [r["image"] for r in jsonl_images(tmp_path / "deep.jsonl")]
    assert names == [str(tmp_path / "set" / f"img{k:04d}.png") for k in range(3)] + [
        str(tmp_path / "set" / "sub" / f"img{k:04d}.png") for k in range(2)]
    assert len(deep) == 2


def test_an_empty_folder_is_one_line_with_a_hint(capsys, tmp_path):
    (tmp_path / "empty" / "inner").mkdir(parents=True)
    status, out, err = run(capsys, "detect", tmp_path / "empty")
    assert status == 2 and out == ""
    assert only_error(err) == (f"{tmp_path / 'empty'}: is a directory with no pictures or "
                               "videos in it (it has subfolders: --recursive looks in them)")


def test_a_quoted_glob_is_expanded_by_cornerpipe(capsys, tmp_path):
    folder_of_pictures(tmp_path / "a", 2)
    folder_of_pictures(tmp_path / "b" / "c", 1)
    status, _, err = run(capsys, "detect", str(tmp_path / "**" / "img*.png"), "--csv",
                         tmp_path / "c.csv", "-q")
    assert status == 0 and err == []
    with open(tmp_path / "c.csv", newline="") as file:
        names = list(dict.fromkeys(row[0] for row in list(csv.reader(file))[1:]))
    assert names == [str(tmp_path / "a" / "img0000.png"), str(tmp_path / "a" / "img0001.png"),
                     str(tmp_path / "b" / "c" / "img0000.png")]
    status, out, err = run(capsys, "detect", str(tmp_path / "none*.png"))
    assert status == 2 and out == ""
    assert only_error(err) == f"{tmp_path / 'none*.png'}: no file matches this pattern"


def test_a_picture_on_standard_input(tmp_path):
    pixels = picture(40, 30, 3)
    data = io.BytesIO()
    Image.fromarray(pixels).save(data, format="PNG")
    child = process("detect", "-", "--json", "-", stdin=subprocess.PIPE, text=False)
    out, err = child.communicate(data.getvalue(), timeout=120)
    assert child.returncode == 0, err
    [record] = json.loads(out)["images"]
    assert record["image"] == "stdin"
    assert record["corners"] == detect(pixels).to_dict()["corners"] and record["corners"]


@pytest.mark.parametrize("extension", [".gif", ".png", ".tif"])
def test_every_frame_of_an_animated_picture_or_multipage_tiff(capsys, tmp_path, extension):
    frames = [picture(32, 28, seed) for seed in range(4)]
    path = tmp_path / f"movie{extension}"
    options = {"duration": 100, "disposal": 1} if extension == ".gif" else {}
    Image.fromarray(frames[0]).save(path, save_all=True,
                                    append_images=[Image.fromarray(f) for f in frames[1:]],
                                    **options)
    with Image.open(path) as opened:
        assert opened.n_frames == 4
        expected = []
        for index in range(4):
            opened.seek(index)
            expected.append(np.asarray(opened.convert("L")))
    status, _, err = run(capsys, "detect", path, "--jsonl", tmp_path / "all.jsonl", "-q")
    assert status == 0, err
    records = jsonl_images(tmp_path / "all.jsonl")
    assert [r["image"] for r in records] == [f"{path}#{k}" for k in range(4)]
    assert [r["corners"] for r in records] == [detect(p).to_dict()["corners"] for p in expected]
    status, _, _ = run(capsys, "detect", path, "--frames", "1::2", "--jsonl",
                       tmp_path / "some.jsonl")
    assert [r["image"] for r in jsonl_images(tmp_path / "some.jsonl")] == [f"{path}#1",
                                                                           f"{path}#3"]


def test_frames_option_is_checked(capsys, tmp_path):
    status, out, err = run(capsys, "detect", "--frames", "5:1:0")
    assert status == 2 and out == ""
    assert only_error(err) == ("argument --frames: expected START:STOP:STEP with non-negative "
                               "integers (STEP at least 1), not '5:1:0'")


def test_exif_orientation_is_applied_and_said(capsys, tmp_path):
    pixels = picture(60, 36, 4)
    exif = Image.Exif()
    exif[0x0112] = 6   # stored turned: rotate 90 degrees clockwise to view
    path = save(tmp_path / "phone.png", pixels, exif=exif)
    status, _, err = run(capsys, "detect", path, "--json", tmp_path / "c.json")
    assert status == 0
    assert err == [f"{path}: turned upright by its EXIF orientation (6)"]
    [record] = json_images(tmp_path / "c.json")
    upright = np.ascontiguousarray(np.rot90(pixels, -1))
    assert (record["width"], record["height"]) == (36, 60)
    assert record["corners"] == detect(upright).to_dict()["corners"] and record["corners"]
    assert np.array_equal(cornerpipe.load_image(path), upright)


def test_16_bit_pictures_need_an_explicit_conversion(capsys, tmp_path):
    rng = np.random.default_rng(8)
    deep = (rng.integers(0, 4096, (30, 40)) * 16).astype(np.uint16)   # 12 bits, shifted
    path = save(tmp_path / "deep.png", deep)
    status, out, err = run(capsys, "detect", path)
    assert status == 1 and out == ""   # that image's failure
    assert only_error(err) == (f"{path}: 16-bit gray images have more than 8 bits per pixel; "
                               "say how to make them 8-bit with --from-16-bit high-byte or "
                               "--from-16-bit scale (no silent rescaling)")
    status, _, err = run(capsys, "detect", path, "--from-16-bit", "high-byte", "--json",
                         tmp_path / "h.json")
    assert status == 0 and err == [f"{path}: took the high byte of its 16-bit samples"]
    [record] = json_images(tmp_path / "h.json")
    assert record["corners"] == detect((deep >> 8).astype(np.uint8)).to_dict()["corners"]
    status, _, err = run(capsys, "detect", path, "--from-16-bit", "scale", "--json",
                         tmp_path / "s.json")
    low, high = int(deep.min()), int(deep.max())
    assert status == 0 and err == [f"{path}: scaled its 16-bit samples {low}..{high} to 0..255"]
    scaled = np.rint((deep.astype(np.int64) - low) * (255 / (high - low))).astype(np.uint8)
    assert np.array_equal(cornerpipe.load_image(path, from_16_bit="scale"), scaled)
    [record] = json_images(tmp_path / "s.json")
    assert record["corners"] == detect(scaled).to_dict()["corners"]
    with pytest.raises(cornerpipe.ImageError, match="from_16_bit high-byte or from_16_bit"):
        cornerpipe.load_image(path)


# --- a video -----------------------------------------------------------------------------------

def test_a_ten_second_video_gives_one_result_per_frame_equal_to_detecting_each_frame(capsys,
                                                                                       tmp_path):
    import av
    path = tmp_path / "walk.mp4"
    base = np.asarray(Image.fromarray(picture(320, 240, 7)).resize((640, 480)))
    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=10)   # 10 s at 10 frames/s
        stream.width, stream.height, stream.pix_fmt = 640, 480, "yuv420p"
        for index in range(100):
            frame = np.roll(base, 3 * index, axis=1)
            video = av.VideoFrame.from_ndarray(np.stack([frame] * 3, axis=2), format="rgb24")
            container.mux(stream.encode(video))
        container.mux(stream.encode())
    with av.open(str(path)) as container:
        assert float(container.duration / av.time_base) == pytest.approx(10, abs=0.2)
        decoded = [frame.to_ndarray(format="gray") for frame in container.decode(video=0)]
    assert len(decoded) == 100
    status, _, err = run(capsys, "detect", path, "--jsonl", tmp_path / "v.jsonl", "-q")
    assert status == 0 and err == []
    records = jsonl_images(tmp_path / "v.jsonl")
    assert [r["image"] for r in records] == [f"{path}#{k}" for k in range(100)]
    for record, frame in zip(records, decoded):
        assert (record["width"], record["height"]) == (640, 480)
        assert record["corners"] == detect(frame).to_dict()["corners"]
    assert sum(len(r["corners"]) for r in records) > 100
    status, _, _ = run(capsys, "detect", path, "--frames", "10:40:10", "--jsonl",
                       tmp_path / "s.jsonl")
    assert [r["image"] for r in jsonl_images(tmp_path / "s.jsonl")] == [
        f"{path}#{k}" for k in (10, 20, 30)]


# --- nothing lost ------------------------------------------------------------------------------

def test_an_interrupted_600_image_run_keeps_every_finished_image_in_valid_files(tmp_path):
    folder_of_pictures(tmp_path / "many", 600, size=128)
    csv_file, jsonl_file, json_file = (tmp_path / "c.csv", tmp_path / "c.jsonl",
                                       tmp_path / "c.json")
    # The golden model is slow enough (some ms a picture) to interrupt the run half-way.
    child = process("detect", tmp_path / "many", "--backend", "reference", "--jobs", "2",
                    "--csv", csv_file, "--jsonl", jsonl_file, "--json", json_file)
    # The files are put in place at the end: the summaries say how far the run is.
    summaries = "".join(child.stdout.readline() for _ in range(30))
    child.send_signal(signal.SIGINT)
    out, err = summaries + child.stdout.read(), child.stderr.read()
    child.wait(timeout=120)
    assert child.returncode == 130, err
    assert "Traceback" not in err
    last = err.splitlines()[-1]
    assert last.startswith(f"{ERROR}interrupted after ") and last.endswith(" of 600 images")
    finished = int(last.split()[-4])
    assert 30 <= finished < 600
    names = [str(tmp_path / "many" / f"img{k:04d}.png") for k in range(finished)]
    lines = jsonl_file.read_text().splitlines()
    assert [json.loads(line)["image"] for line in lines] == names   # every line whole
    assert [r["image"] for r in json_images(json_file)] == names      # a complete document
    with open(csv_file, newline="") as file:
        rows = list(csv.reader(file))
    assert rows[0] == ["image", "x", "y", "score"]
    assert list(dict.fromkeys(row[0] for row in rows[1:])) == names   # every image has corners
    assert len(rows) - 1 == sum(len(json.loads(line)["corners"]) for line in lines)
    assert out.count("\n") == finished   # one summary per finished image


def test_an_overlay_that_fails_later_loses_no_result(capsys, tmp_path, monkeypatch):
    pixels = folder_of_pictures(tmp_path / "set", 3)
    real = runner.write_overlay

    def write_overlay(path, *args):
        if "img0001" in str(path):
            raise PermissionError(13, "Permission denied")
        real(path, *args)

    monkeypatch.setattr(runner, "write_overlay", write_overlay)
    status, out, err = run(capsys, "detect", tmp_path / "set", "--jobs", "1", "--overlay",
                           tmp_path / "ov" / "o.png", "--jsonl", tmp_path / "c.jsonl")
    assert status == 1
    assert only_error([line for line in err if line.startswith(ERROR)]) == \
        f"--overlay {tmp_path / 'ov' / 'o-img0001.png'}: Permission denied"
    records = jsonl_images(tmp_path / "c.jsonl")
    assert [r["corners"] for r in records] == [detect(p).to_dict()["corners"] for p in pixels]
    assert sorted(p.name for p in (tmp_path / "ov").iterdir()) == ["o-img0000.png",
                                                                  "o-img0002.png"]


def test_jsonl_to_standard_output_and_two_standard_outputs_refused(capsys, tmp_path):
    pixels = folder_of_pictures(tmp_path / "set", 2)
    status, out, err = run(capsys, "detect", tmp_path / "set", "--jsonl", "-")
    assert status == 0
    assert [json.loads(line)["corners"] for line in out.splitlines()] == [
        detect(p).to_dict()["corners"] for p in pixels]
    assert len(err) == 2   # the summaries went to stderr
    status, out, err = run(capsys, "detect", tmp_path / "set", "--jsonl", "-", "--csv", "-")
    assert status == 2 and out == ""
    assert only_error(err) == ("--jsonl and --csv both write to standard output ('-'); give "
                               "all but one of them a file")


def test_an_overlay_of_a_folder_image_that_is_an_input_is_refused(capsys, tmp_path):
    folder_of_pictures(tmp_path / "set", 2)
    # Two images give o-img0000.png and o-img0001.png beside the template: name it so.
    target = tmp_path / "set" / "o.png"
    victim = tmp_path / "set" / "o-img0000.png"
    save(victim, picture(24, 24, 9))
    before = victim.read_bytes()
    status, out, err = run(capsys, "detect", tmp_path / "set" / "img0000.png",
                           tmp_path / "set" / "img0001.png", victim, "--overlay", target)
    assert status == 2 and out == ""
    assert "is an input image: it would be overwritten" in only_error(err)
    assert victim.read_bytes() == before


@pytest.mark.parametrize("name", ["a b", "", "9x", "a-b"])
def test_verilog_name_must_be_an_identifier(capsys, tmp_path, name):
    target = tmp_path / "fast.v"
    status, out, err = run(capsys, "verilog", "--max-width", "16", "--name", name, "-o", target)
    assert status == 2 and out == ""
    assert only_error(err) == ("--name must be a Verilog identifier (a letter or _, then "
                               f"letters, digits, _ or $), not {name!r}")
    assert not target.exists()


@pytest.mark.parametrize("argv, message", [
    (["verilog", "--max-width", "100000000", "-o", "x.v"],
     "--max-width must be at most 16384, not 100000000"),
    (["verilog", "--max-height", "100000000", "-o", "x.v"],
     "--max-height must be at most 65536, not 100000000"),
    (["simulate", "--max-width", "100000000"],
     "--max-width must be at most 16384, not 100000000"),
    (["synth", "--target", "ice40-hx8k", "--max-width", "100000000"],
     "--max-width must be at most 16384, not 100000000"),
])
def test_sizes_beyond_the_line_buffers_are_refused_before_elaborating(capsys, tmp_path, argv,
                                                                      message):
    from unused_elaboratables import never_elaborated
    os.chdir(tmp_path)
    start = time.perf_counter()
    with never_elaborated():
        status, out, err = run(capsys, *argv)
    assert status == 2 and out == ""
    assert only_error(err).endswith(message)
    assert time.perf_counter() - start < 5 and not (tmp_path / "x.v").exists()


def test_report_output_to_standard_output_is_refused(capsys):
    status, out, err = run(capsys, "report", "--output", "-")
    assert status == 2 and out == ""
    assert only_error(err) == ("--output needs a file: the report is a Markdown file with its "
                               "JSON and its plot beside it, not one stream")


def test_vcd_paths_are_checked_like_every_output(capsys, tmp_path):
    image = save(tmp_path / "tiny.png", picture(12, 9, seed=4))
    status, out, err = run(capsys, "simulate", image, "--vcd", image)
    assert status == 2 and out == ""
    assert only_error(err) == f"--vcd {image} is an input image: it would be overwritten"
    blocker = tmp_path / "file"
    blocker.write_text("")
    status, out, err = run(capsys, "simulate", image, "--vcd", blocker / "w.vcd")
    assert status == 2
    assert only_error(err) == f"--vcd {blocker / 'w.vcd'} cannot be made: {blocker} is not a " \
                              "directory"
    status, out, err = run(capsys, "simulate", image, "--vcd", "-")
    assert status == 2
    assert only_error(err) == "--vcd needs a file: a waveform does not go to standard output"


@pytest.mark.amaranth_sim
def test_simulate_json_records_the_simulation(capsys, tmp_path):
    image = save(tmp_path / "tiny.png", picture(16, 12, seed=5))
    status, _, err = run(capsys, "simulate", image, "--simulator", "amaranth", "--json",
                         tmp_path / "s.json")
    assert status == 0, err
    [record] = json_images(tmp_path / "s.json")
    simulation = record["simulation"]
    assert simulation["simulator"] == "amaranth" and simulation["lanes"] == 1
    assert simulation["matches"] is True and simulation["mismatched_pixels"] == 0
    assert simulation["keypoints_match"] is True and simulation["cycles"] > 16 * 12
    assert record["corners"] == detect(picture(16, 12, seed=5)).to_dict()["corners"]


# --- feedback ----------------------------------------------------------------------------------

def test_a_progress_bar_on_a_terminal_and_none_with_quiet(capsys, tmp_path, monkeypatch):
    folder_of_pictures(tmp_path / "set", 3)
    monkeypatch.setattr(runner, "_stderr_is_terminal", lambda: True)
    status, out, err = run(capsys, "detect", tmp_path / "set", "--csv", tmp_path / "c.csv")
    assert status == 0
    assert "3/3" in "\n".join(err) and "image/s" in "\n".join(err)
    assert out.count("\n") == 3
    status, out, err = run(capsys, "detect", tmp_path / "set", "--csv", tmp_path / "c.csv",
                           "--quiet")
    assert status == 0 and out == "" and err == []


def test_no_progress_bar_when_stderr_is_not_a_terminal(capsys, tmp_path):
    folder_of_pictures(tmp_path / "set", 3)
    status, _, err = run(capsys, "detect", tmp_path / "set", "--csv", tmp_path / "c.csv")
    assert status == 0 and err == []


def _first_compile(tmp_path):
    """``cornerpipe detect`` on a small picture with nothing in numba's cache: (its exit
    status, stdout, stderr, the picture, the cache it compiled into). The suite's warm-up
    (conftest.py, warm_up.py) is such a run when it found the cache empty, as on a fresh
    clone; otherwise it is made here, on a cache of its own."""
    folder = os.environ.get(warm_up.FOLDER)
    if folder is not None:
        status = Path(folder) / "status"
        deadline = time.monotonic() + 300
        while not status.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert status.exists(), f"the suite's warm-up wrote no status into {folder}"
        err = (Path(folder) / "err").read_text()
        if err:
            return (int(status.read_text()), (Path(folder) / "out").read_text(), err,
                    Path(folder) / "small.png", None)
    image = warm_up.small_picture(tmp_path)
    cache = tmp_path / "numba"
    child = process("detect", image, env={"NUMBA_CACHE_DIR": str(cache)})
    out, err = child.communicate(timeout=300)
    return child.returncode, out, err, image, cache


def test_the_first_cpu_kernel_compile_announces_itself(tmp_path):
    """An empty numba cache: the kernel compiles (some 30 s), and says so first."""
    status, out, err, image, cache = _first_compile(tmp_path)
    assert status == 0, err
    lines = err.splitlines()
    assert lines[0] == "compiling the CPU kernel (once per machine; about 30 s)..."
    assert re.fullmatch(r"compiled the CPU kernel in [\d.]+ s; numba keeps it in .+", lines[1])
    assert cache is None or str(cache) in lines[1]
    summary = f"{image}: {warm_up.SIZE[0]} x {warm_up.SIZE[1]}"
    assert out.startswith(summary)
    # The next run loads the kernel from that cache, and says nothing of it however long the
    # load takes on a busy machine.
    child = process("detect", image, env={} if cache is None else {"NUMBA_CACHE_DIR": str(cache)})
    again, err = child.communicate(timeout=300)
    assert child.returncode == 0 and err == "" and again.startswith(summary)


def test_max_corners_keeps_the_best(capsys, tmp_path):
    pixels = picture(64, 48, 2)
    path = save(tmp_path / "p.png", pixels)
    status, _, _ = run(capsys, "detect", path, "--max-corners", "5", "--json", tmp_path / "c.json")
    assert status == 0
    [record] = json_images(tmp_path / "c.json")
    assert record["corners"] == detect(pixels, max_corners=5).to_dict()["corners"]
    assert len(record["corners"]) == 5
    status, out, err = run(capsys, "detect", path, "--max-corners", "0")
    assert status == 2 and only_error(err) == ("argument --max-corners: expected a positive "
                                               "integer, not '0'")


# --- throughput: all cores, a cluster ----------------------------------------------------------

def test_jobs_give_the_same_results_in_input_order(capsys, tmp_path):
    folder_of_pictures(tmp_path / "set", 40)
    outputs = []
    for jobs in ("1", "2", "5"):
        target = tmp_path / f"c{jobs}.jsonl"
        status, _, _ = run(capsys, "detect", tmp_path / "set", "--jobs", jobs, "--jsonl", target)
        assert status == 0
        outputs.append(target.read_bytes())
    assert outputs[0] == outputs[1] == outputs[2]


def test_a_dask_cluster_gives_results_identical_to_the_local_run(capsys, tmp_path):
    from distributed import LocalCluster
    pixels = folder_of_pictures(tmp_path / "set", 30)
    status, _, _ = run(capsys, "detect", tmp_path / "set", "--jsonl", tmp_path / "local.jsonl",
                       "--overlay", tmp_path / "local" / "o.png")
    assert status == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                      processes=True) as cluster:
        status, out, err = run(capsys, "detect", tmp_path / "set", "--scheduler",
                               cluster.scheduler_address, "--jsonl", tmp_path / "dask.jsonl",
                               "--overlay", tmp_path / "dask" / "o.png")
    assert status == 0, err
    local, remote = tmp_path / "local.jsonl", tmp_path / "dask.jsonl"
    assert remote.read_bytes() == local.read_bytes()
    assert len(jsonl_images(remote)) == len(pixels)
    overlays = sorted(p.name for p in (tmp_path / "dask").iterdir())
    assert overlays == sorted(p.name for p in (tmp_path / "local").iterdir())
    assert all((tmp_path / "dask" / n).read_bytes() == (tmp_path / "local" / n).read_bytes()
               for n in overlays)


@pytest.mark.parametrize("address, reason", [
    ("nonsense", "missing port number"),
    ("foo://host:8786", "unknown address scheme 'foo'"),
    ("tcp://no-such-host.invalid:8786", "")])
def test_a_scheduler_address_that_leads_nowhere_is_one_line_at_once(tmp_path, address, reason):
    # In a process of its own: a Dask Client that failed to start used to spend a minute
    # closing itself at exit, then print its traceback. And the outputs of an earlier run
    # stay as they were: the cluster is reached before they are opened.
    folder_of_pictures(tmp_path / "set", 2)
    earlier = {tmp_path / "corners.csv": "image,x,y,score\nold,1,2,3\n",
               tmp_path / "corners.jsonl": '{"image": "old"}\n'}
    for path, text in earlier.items():
        path.write_text(text)
    child = process("detect", tmp_path / "set", "--csv", tmp_path / "corners.csv",
                    "--jsonl", tmp_path / "corners.jsonl", "--overlay", tmp_path / "o" / "x.png",
                    "--scheduler", address)
    _, err = child.communicate(timeout=45)
    assert child.returncode == 2
    message = only_error(err.splitlines())
    assert message.startswith(f"--scheduler {address!r}: ") and reason in message
    assert {path: path.read_text() for path in earlier} == earlier
    assert not (tmp_path / "o").exists()


def peak_rss_kib(argv):
    """Peak resident memory (KiB) of ``python -m cornerpipe ARGV``, in a wrapper process of
    its own so that no other child's peak is mixed in."""
    wrapper = ("import resource, subprocess, sys; "
               "code = subprocess.run([sys.executable, '-m', 'cornerpipe', *sys.argv[1:]], "
               "stdout=subprocess.DEVNULL).returncode; "
               "assert code == 0, code; "
               "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    env = {**os.environ, "PYTHONPATH": str(SOURCE)}
    result = subprocess.run([sys.executable, "-c", wrapper, *map(str, argv)], env=env,
                            capture_output=True, text=True, timeout=300, check=True)
    return int(result.stdout)


def test_memory_does_not_grow_with_the_number_of_images(tmp_path):
    folder_of_pictures(tmp_path / "small", 100, size=64)
    large = tmp_path / "large"
    large.mkdir()
    for index in range(1000):
        (large / f"img{index:04d}.png").write_bytes(
            (tmp_path / "small" / f"img{index % 100:04d}.png").read_bytes())
    peaks = [peak_rss_kib(["detect", folder, "--csv", tmp_path / "c.csv", "--jsonl",
                           tmp_path / "c.jsonl", "--json", tmp_path / "c.json"])
             for folder in (tmp_path / "small", large)]
    print(f"peak RSS: 100 images {peaks[0] / 1024:.1f} MiB, 1000 images "
          f"{peaks[1] / 1024:.1f} MiB")
    assert peaks[1] - peaks[0] < 8 * 1024   # KiB: the 900 more images keep nothing
