"""``cornerpipe track`` and :func:`cornerpipe.tracking.track`: a camera moved over a real photo
along a known path, the homographies estimated from cornerpipe's ORB features against the
true ones and against OpenCV's ORB on the same frames, and the command's outputs."""

import json

import numpy as np
import pytest

import cornerpipe
from cornerpipe.grid import resolve_grid
from cornerpipe.tracking import cpu_extractor, orb_reference, track
from cornerpipe.tracking.synthetic import corner_error, moving_camera
from real_images import gray_image
from support import only_error, run

SIZE = (640, 480)


@pytest.fixture(scope="module")
def camera_path():
    """100 noisy 640 x 480 frames of scikit-image's astronaut and the true homographies."""
    return list(moving_camera(gray_image("astronaut"), frames=100, size=SIZE, noise=3.0,
                              seed=2))


def test_the_cpu_path_follows_the_camera_within_a_pixel(camera_path):
    frames = [frame for frame, _ in camera_path]
    records = list(track(frames))
    assert [record["frame"] for record in records] == list(range(100))
    errors = [corner_error(record["homography"], truth, SIZE)
              for record, (_, truth) in zip(records[1:], camera_path[1:])]
    assert np.median(errors) <= 1.0, np.median(errors)
    assert records[0]["homography"] is None and records[0]["keyframe_renewed"]
    # As many of the matches survive RANSAC as of OpenCV's ORB at one level on the same
    # frames, or more: its features are ours but for the angle, which ours quantise to
    # orb.BINS bins (docs/tracking.md measures what fewer would cost).
    ours = np.median([record["inliers"] / record["matches"] for record in records[1:]])
    reference = list(track(frames, extractor=orb_reference(1)))
    theirs = np.median([record["inliers"] / record["matches"] for record in reference[1:]])
    assert ours >= theirs, (ours, theirs)
    # The keyframe's homography maps the keyframe to this frame: the product of the steps.
    record = next(record for record in records[5:] if record["keyframe"] is not None
                  and record["keyframe"] < record["frame"] - 2)
    product = np.eye(3)
    for _, truth in camera_path[record["keyframe"] + 1:record["frame"] + 1]:
        product = truth @ product
    assert corner_error(record["keyframe_homography"], product, SIZE) <= 2.0


def test_the_ratio_test_and_a_camera_matrix(camera_path):
    frames = [frame for frame, _ in camera_path[:4]]
    records = list(track(frames, matcher="ratio", ratio=0.7, camera=(500, 500, 320, 240)))
    assert all(record["matches"] > 50 for record in records[1:])
    pose = records[1]["pose"]
    rotation = np.array(pose["rotation"])
    assert np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)
    assert len(pose["translation"]) == 3 and pose["inliers"] > 0


def test_the_command_writes_records_a_video_and_a_plot(capsys, tmp_path, camera_path):
    import av
    video = tmp_path / "path.mp4"
    with av.open(str(video), "w") as container:
        stream = container.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = 320, 240, "yuv420p"
        for frame, _ in camera_path[:8]:
            picture = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame[::2, ::2]),
                                                 format="gray")
            for packet in stream.encode(picture):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    records, overlay, plot, reference = (tmp_path / name for name in (
        "track.jsonl", "overlay.mp4", "track.png", "orb.jsonl"))
    status, _, err = run(capsys, "track", video, "--jsonl", records, "--video", overlay,
                         "--plot", plot, "--reference", reference, "--max-features", 300,
                         "--quiet")
    assert status == 0, err
    lines = [json.loads(line) for line in records.read_text().splitlines()]
    assert [line["frame"] for line in lines] == list(range(8))
    assert all(len(line["homography"]) == 3 for line in lines[1:])
    assert lines[3]["features"] <= 300 and set(lines[3]["seconds"]) == {"features", "match",
                                                                        "estimate"}
    theirs = [json.loads(line) for line in reference.read_text().splitlines()]
    assert [line["detector"] for line in theirs] == ["orb-1"] * 8 + ["orb-8"] * 8
    with av.open(str(overlay)) as container:
        assert sum(1 for _ in container.decode(video=0)) == 8
    assert plot.stat().st_size > 1000


def test_a_grid_spreads_the_corners_before_they_are_described(camera_path):
    """ORB-SLAM's order: the corners inside the edge, the best four of each 32 x 32 cell by
    their Harris response, at most 300 of them, every cell's best first; then described."""
    grid = resolve_grid((32, 32), threshold=20, per_cell=4, rank="harris")
    frames = [frame for frame, _ in camera_path[:3]]

    def cells(features):
        counts = {}
        for x, y in features.points.astype(int):
            counts[x // 32, y // 32] = counts.get((x // 32, y // 32), 0) + 1
        return counts
    every = cpu_extractor(max_features=None, grid=grid)(frames[0])
    extract = cpu_extractor(max_features=300, grid=grid)
    capped = extract(frames[0])
    assert len(every) > 300 and len(capped) == 300 and capped.descriptors.shape == (300, 32)
    assert max(cells(every).values()) == 4 and len(cells(every)) >= 100
    # The cap takes every cell's best before the others.
    assert set(cells(capped)) == set(cells(every))
    points = every.points.astype(int)
    assert ((points >= 31) & (points < np.array(SIZE) - 31)).all()
    records = list(track(frames, extractor=extract))
    assert all(record["inliers"] > 50 for record in records[1:])


def test_a_prefilter_finds_the_corners_and_the_picture_as_it_is_describes_them(camera_path):
    frame = camera_path[0][0]
    plain = cpu_extractor(max_features=None)(frame)
    smoothed = cpu_extractor(max_features=300, prefilter="gauss3")(frame)
    corners = cornerpipe.detect(frame, 20, preset="opencv", prefilter="gauss3")
    found = set(zip(corners.x.tolist(), corners.y.tolist()))
    points = [tuple(point) for point in smoothed.points.astype(int).tolist()]
    assert len(points) == 300 and set(points) <= found
    # Where the plain picture has a keypoint at the same place, the descriptor is the same:
    # orientation and samples come from the unfiltered picture.
    described = {tuple(point): row for point, row in zip(plain.points.astype(int).tolist(),
                                                          plain.descriptors)}
    shared = [(described[point], row) for point, row in zip(points, smoothed.descriptors)
              if point in described]
    assert len(shared) > 50 and len(shared) < len(points)
    assert all((theirs == ours).all() for theirs, ours in shared)


@pytest.mark.verilator
def test_the_ip_core_in_verilator_gives_the_cpu_path_s_records(capsys, tmp_path):
    """The first frames of the built-in path through the IP core (its registers, its video
    and keypoint streams, in Verilator): every record but its times the CPU path's."""
    records = {}
    for backend in ("cpu", "ip"):
        path = tmp_path / f"{backend}.jsonl"
        status, _, err = run(capsys, "track", "--frames", "0:3", "--backend", backend,
                             "--jsonl", path, "--quiet")
        assert status == 0, err
        records[backend] = [json.loads(line) for line in path.read_text().splitlines()]
        for record in records[backend]:
            del record["seconds"]
    assert len(records["ip"]) == 3 and records["ip"][1]["inliers"] > 100
    assert records["ip"] == records["cpu"]


@pytest.mark.parametrize("argv, message", [
    (["--port", "socket://127.0.0.1:1", "--backend", "ip"],
     "--port takes the corners from the board: it does not go with --backend ip"),
    (["--grid", "32x32", "--backend", "ip"],
     "--grid spreads the CPU path's corners: it does not go with --backend ip"),
    (["--per-cell", "2"], "--per-cell needs a --grid"),
    (["--prefilter", "gauss3", "--port", "socket://127.0.0.1:1"],
     "--prefilter does not go with --port: the boards are built without one"),
    (["--ratio", "1.5"], "argument --ratio: expected a number between 0 and 1, not '1.5'"),
    (["--camera", "1,2,3"], "argument --camera: expected fx,fy,cx,cy"),
    (["--threshold", "300"], "--threshold must be"),
    (["--max-features", "0"], "argument --max-features: expected a positive integer"),
])
def test_bad_track_option_is_one_error_line(capsys, tmp_path, argv, message):
    status, _, err = run(capsys, "track", tmp_path, *argv)
    assert status == 2
    assert message in only_error(err)
