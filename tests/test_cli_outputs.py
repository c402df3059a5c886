"""Nothing lost, for real (issue 29): outputs replaced whole, and only by a run that recorded
an image; folders that do not exist refused; every bad image that image's failure (exit 1);
Ctrl-C and SIGTERM acted on at once, simulators included; --frames outside a video refused."""

import hashlib
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pictures import picture
from support import ERROR, only_error, process, run, save


@pytest.fixture(autouse=True, scope="module")
def _kernel_loaded():
    """The CPU kernel loaded (or compiled) first: ``detect`` then says nothing of it."""
    from cornerpipe.cpu import warm_up
    warm_up()


EARLIER = {"c.csv": "image,x,y,score\nold.png,1,2,3\n",
           "c.jsonl": '{"image": "old.png"}\n',
           "c.json": '{"schema": 1, "images": [{"image": "old.png"}]}\n'}


def earlier_outputs(folder):
    """The files an earlier run left in ``folder``, and the options that write them again."""
    for name, text in EARLIER.items():
        (folder / name).write_text(text)
    return ["--csv", folder / "c.csv", "--jsonl", folder / "c.jsonl", "--json", folder / "c.json"]


def digests(folder):
    """Every file in ``folder`` (hidden ones too) by its SHA-256."""
    return {path.name: hashlib.sha256(path.read_bytes()).hexdigest()
            for path in sorted(folder.iterdir()) if path.is_file()}


def pictures_in(folder, count, size=(24, 24)):
    folder.mkdir(parents=True, exist_ok=True)
    return [save(folder / f"img{index:03d}.png", picture(*size, index % 8))
            for index in range(count)]


def jsonl_names(path):
    return [json.loads(line)["image"] for line in Path(path).read_text().splitlines()]


# --- outputs replaced whole ---------------------------------------------------------------

def _missing_file(tmp_path):
    return [tmp_path / "inputs" / "missing.png"], 2


def _empty_folder(tmp_path):
    (tmp_path / "inputs" / "empty").mkdir()
    return [tmp_path / "inputs" / "empty"], 2


def _folder_without_pictures(tmp_path):
    (tmp_path / "inputs" / "notes").mkdir()
    (tmp_path / "inputs" / "notes" / "readme.txt").write_text("no pictures here\n")
    return [tmp_path / "inputs" / "notes"], 2


def _glob_matching_nothing(tmp_path):
    return [str(tmp_path / "inputs" / "none*.png")], 2


def _only_bad_images(tmp_path):
    bad = tmp_path / "inputs" / "bad.png"
    bad.write_text("not a picture\n")
    return [bad], 1


def _second_output_refused(tmp_path):
    [good] = pictures_in(tmp_path / "inputs" / "set", 1)
    return [good, "--overlay", tmp_path / "no" / "such" / "o.png"], 2


@pytest.mark.parametrize("case", [_missing_file, _empty_folder, _folder_without_pictures,
                                  _glob_matching_nothing, _only_bad_images,
                                  _second_output_refused])
def test_a_run_that_records_no_image_leaves_every_earlier_output_as_it_was(capsys, tmp_path,
                                                                          case):
    (tmp_path / "inputs").mkdir()
    results = tmp_path / "results"
    results.mkdir()
    outputs = earlier_outputs(results)
    before = digests(results)
    argv, expected = case(tmp_path)
    status, out, err = run(capsys, "detect", *argv, *outputs)
    assert status == expected and out == ""
    only_error(err)
    assert digests(results) == before   # byte for byte, and no file left beside them


def test_the_files_are_replaced_only_when_the_run_ends(capsys, tmp_path, monkeypatch):
    images = pictures_in(tmp_path / "set", 3)
    outputs = earlier_outputs(tmp_path)
    before = digests(tmp_path)
    seen = []
    module = sys.modules["cornerpipe.detect"]   # the package's `detect` is the function
    real = module.detect

    def detect(*args, **options):   # what a reader of the files sees during the run
        seen.append({name: digest for name, digest in digests(tmp_path).items()
                     if name in EARLIER})
        return real(*args, **options)

    monkeypatch.setattr(module, "detect", detect)
    status, _, err = run(capsys, "detect", tmp_path / "set", "--jobs", "1", *outputs)
    assert status == 0, err
    assert seen == [{name: before[name] for name in EARLIER}] * 3
    assert jsonl_names(tmp_path / "c.jsonl") == [str(path) for path in images]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["c.csv", "c.json", "c.jsonl",
                                                                "set"]


def test_a_run_that_fails_after_some_images_keeps_them_and_exits_1(capsys, tmp_path):
    [first, second] = pictures_in(tmp_path / "set", 2)
    bad = tmp_path / "set" / "bad.png"
    bad.write_text("not a picture\n")
    outputs = earlier_outputs(tmp_path)
    status, _, err = run(capsys, "detect", first, bad, second, *outputs)
    assert status == 1
    assert only_error(err) == f"{bad}: not an image Pillow can read"
    assert jsonl_names(tmp_path / "c.jsonl") == [str(first), str(second)]
    assert [r["image"] for r in json.loads((tmp_path / "c.json").read_text())["images"]] == [
        str(first), str(second)]


def test_a_replaced_file_keeps_its_mode(capsys, tmp_path):
    [image] = pictures_in(tmp_path / "set", 1)
    target = tmp_path / "c.csv"
    target.write_text("old\n")
    target.chmod(0o640)
    status, _, _ = run(capsys, "detect", image, "--csv", target)
    assert status == 0 and target.read_text().startswith("image,x,y,score\n")
    assert target.stat().st_mode & 0o777 == 0o640


@pytest.mark.parametrize("option, name, missing", [
    ("--csv", "a/c.csv", "a"), ("--jsonl", "a/b/c.jsonl", "a/b"), ("--json", "a/c.json", "a"),
    ("--overlay", "a/b/o.png", "a")])
def test_an_output_whose_folder_does_not_exist_is_refused(capsys, tmp_path, option, name,
                                                          missing):
    [image] = pictures_in(tmp_path / "set", 1)
    status, out, err = run(capsys, "detect", image, option, tmp_path / name)
    assert status == 2 and out == ""
    assert only_error(err) == (f"{option} {tmp_path / name} cannot be made: "
                               f"{tmp_path / missing} does not exist")
    assert sorted(path.name for path in tmp_path.iterdir()) == ["set"]


def test_an_overlay_folder_is_made_and_holds_only_the_recorded_images(capsys, tmp_path):
    first, second = pictures_in(tmp_path / "set", 2)
    bad = tmp_path / "set" / "bad.png"
    bad.write_text("not a picture\n")
    status, _, _ = run(capsys, "detect", first, bad, second, "--overlay",
                       tmp_path / "marks" / "o.png")
    assert status == 1
    assert sorted(path.name for path in (tmp_path / "marks").iterdir()) == [
        "o-img000.png", "o-img001.png"]
    status, _, _ = run(capsys, "detect", bad, "--overlay", tmp_path / "none" / "o.png")
    assert status == 1 and not (tmp_path / "none").exists()   # made, and empty: removed


# --- every bad image is that image's failure ------------------------------------------------

def test_a_picture_past_pillows_limit_in_a_batch_is_that_pictures_failure(capsys, tmp_path,
                                                                         monkeypatch):
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 1000)   # refused past 2000 pixels
    first, second = pictures_in(tmp_path / "set", 2)
    large = save(tmp_path / "set" / "large.png", picture(64, 48, 3))
    status, out, err = run(capsys, "detect", first, large, second, "--jsonl",
                           tmp_path / "c.jsonl")
    assert status == 1
    assert only_error(err) == (f"{large}: too large: more than 2000 pixels, Pillow's "
                               "decompression-bomb limit")
    assert jsonl_names(tmp_path / "c.jsonl") == [str(first), str(second)]
    assert [line.split(":")[0] for line in out.splitlines()] == [str(first), str(second)]


def test_a_picture_of_a_mode_not_taken_is_that_pictures_failure(capsys, tmp_path):
    [good] = pictures_in(tmp_path / "set", 1)
    floats = tmp_path / "set" / "float.tif"
    Image.fromarray(np.zeros((20, 20), np.float32)).save(floats)
    status, _, err = run(capsys, "detect", floats, good, "--jsonl", tmp_path / "c.jsonl")
    assert status == 1
    assert only_error(err).startswith(f"{floats}: F images have more than 16 bits per pixel")
    assert jsonl_names(tmp_path / "c.jsonl") == [str(good)]


# --- interrupts ---------------------------------------------------------------------------

def test_a_stopped_map_ends_at_once_and_leaves_its_calls_behind():
    import threading

    from cornerpipe.batch import ordered_map
    stop, release = threading.Event(), threading.Event()

    def call(seconds):
        release.wait(seconds)
        return seconds

    results = ordered_map(call, [0, 30, 30, 30], jobs=2, stop=stop)
    assert next(results) == 0
    threading.Timer(0.2, stop.set).start()
    start = time.monotonic()
    assert list(results) == []
    assert time.monotonic() - start < 1   # not the 30 s of the calls in flight
    release.set()


def test_a_run_that_completed_is_never_reported_as_interrupted(capsys, tmp_path, monkeypatch):
    from cornerpipe.cli import runner
    pictures_in(tmp_path / "set", 3)
    real = runner.Feedback.summary
    said = []

    def summary(self, message):   # Ctrl-C as the last image is being summarised
        real(self, message)
        said.append(message)
        if len(said) == 3:
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(runner.Feedback, "summary", summary)
    status, out, err = run(capsys, "detect", tmp_path / "set", "--jsonl", tmp_path / "c.jsonl")
    assert status == 0 and err == [] and out.count("\n") == 3
    assert len(jsonl_names(tmp_path / "c.jsonl")) == 3


def test_a_second_ctrl_c_ends_the_run_without_finishing_the_files(capsys, tmp_path,
                                                                   monkeypatch):
    import cornerpipe.files
    pictures_in(tmp_path / "set", 3)
    outputs = earlier_outputs(tmp_path)
    before = digests(tmp_path)
    module = sys.modules["cornerpipe.detect"]
    real_detect, real_place = module.detect, cornerpipe.files.place

    def detect(*args, **options):   # the first Ctrl-C, during the second image
        if detect.calls == 1:
            os.kill(os.getpid(), signal.SIGINT)
        detect.calls += 1
        return real_detect(*args, **options)

    def place(*args):   # the second, as the files are being finished
        os.kill(os.getpid(), signal.SIGINT)
        real_place(*args)

    detect.calls = 0
    monkeypatch.setattr(module, "detect", detect)
    monkeypatch.setattr(cornerpipe.files, "place", place)
    status, _, err = run(capsys, "detect", tmp_path / "set", "--jobs", "1", *outputs)
    assert status == 130 and err == [f"{ERROR}interrupted"]
    assert digests(tmp_path) == before   # and nothing left beside them


def read_lines(stream, count, seconds=120):
    lines, deadline = [], time.monotonic() + seconds
    while len(lines) < count and time.monotonic() < deadline:
        lines.append(stream.readline())
    return lines


@pytest.mark.amaranth_sim
def test_ctrl_c_stops_a_simulation_within_a_second(tmp_path):
    quick = save(tmp_path / "quick.png", picture(16, 12, 1))
    slow = save(tmp_path / "slow.png", picture(64, 48, 2))   # some 10 s in Amaranth
    child = process("simulate", quick, slow, "--simulator", "amaranth", "--jsonl",
                    tmp_path / "s.jsonl")
    [first] = read_lines(child.stdout, 1)
    assert first.startswith(f"{quick}: 16 x 12"), child.stderr.read()
    time.sleep(0.5)   # into the second image's simulation
    start = time.monotonic()
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=60)
    seconds = time.monotonic() - start
    assert child.returncode == 130, err
    assert seconds < 1, f"exited {seconds:.2f} s after Ctrl-C"
    assert out == "" and err.splitlines() == [f"{ERROR}interrupted after 1 of 2 images"]
    assert jsonl_names(tmp_path / "s.jsonl") == [str(quick)]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["quick.png", "s.jsonl",
                                                                "slow.png"]


@pytest.mark.parametrize("number, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_run_on_two_jobs_leaves_the_overlays_of_its_records(tmp_path, number,
                                                                           status):
    pictures_in(tmp_path / "set", 300, size=(48, 40))
    marks = tmp_path / "marks"
    child = process("detect", tmp_path / "set", "--backend", "reference", "--jobs", "2",
                    "--jsonl", tmp_path / "c.jsonl", "--overlay", marks / "o.png")
    summaries = read_lines(child.stdout, 10)
    child.send_signal(number)
    out, err = "".join(summaries) + child.stdout.read(), child.stderr.read()
    assert child.wait(timeout=60) == status, err
    *_, last = err.splitlines()
    assert last.startswith(f"{ERROR}interrupted after ") and last.endswith(" of 300 images")
    names = jsonl_names(tmp_path / "c.jsonl")
    assert 10 <= len(names) < 300 and int(last.split()[-4]) == len(names)
    assert out.count("\n") == len(names)
    assert sorted(path.name for path in marks.iterdir()) == [
        f"o-{Path(name).stem}.png" for name in names]   # nothing hidden, nothing more


# --- frames -------------------------------------------------------------------------------

@pytest.fixture
def video(tmp_path):
    import av
    path = tmp_path / "short.mp4"
    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = 32, 32, "yuv420p"
        for index in range(5):
            frame = np.roll(picture(32, 32, 1), 2 * index, axis=1)
            container.mux(stream.encode(av.VideoFrame.from_ndarray(
                np.stack([frame] * 3, axis=2), format="rgb24")))
        container.mux(stream.encode())
    return path


@pytest.mark.parametrize("frames, problem", [
    ("100:", "100: is outside {video}, which has 5 frames (0 to 4)"),
    ("2:9", "2:9 is outside {video}, which has 5 frames (0 to 4)"),
    ("5", "5 is outside {video}, which has 5 frames (0 to 4)"),
    ("3:1", "3:1 names no frame"),
])
def test_frames_outside_a_video_are_refused(capsys, tmp_path, video, frames, problem):
    status, out, err = run(capsys, "detect", video, "--frames", frames, "--jsonl",
                           tmp_path / "c.jsonl")
    assert status == 2 and out == ""
    assert only_error(err) == "--frames " + problem.format(video=video)
    assert not (tmp_path / "c.jsonl").exists()
    status, _, err = run(capsys, "detect", video, "--frames", "1:5:2", "--jsonl",
                         tmp_path / "c.jsonl")
    assert status == 0, err
    assert jsonl_names(tmp_path / "c.jsonl") == [f"{video}#1", f"{video}#3"]
