"""The Python API as people expect it (issue 29): the threshold defaults to the command line's,
``max_corners`` and ``strongest`` give the strongest corners first, ``mask=`` keeps corners
where OpenCV's mask would (in every backend, the simulator and the command line), and a
``repr`` of one line."""

import inspect
import json
import re

import numpy as np
import pytest

import cornerpipe
from cornerpipe import spec
from cornerpipe.cli import build_parser
from cornerpipe.cli.options import fill_detection_defaults
from cornerpipe.detect import BACKENDS
from oracles import opencv_keypoints, points
from real_images import gray_image
from support import only_error, run, save

#: A 64 x 48 crop of scikit-image's coins with a few dozen corners.
COINS = gray_image("coins")[200:248, 200:264]


def random_mask(shape, seed=0):
    """Half of the pixels, at random: many corners on both sides of the mask's edges."""
    return np.random.default_rng(seed).random(shape) < 0.5


# --- the threshold's default -------------------------------------------------------------------

def test_threshold_defaults_to_the_command_lines():
    cli_default = build_parser().parse_args(["simulate"]).threshold
    detect_args = build_parser().parse_args(["detect"])
    fill_detection_defaults(detect_args, orb=False)
    assert cli_default == detect_args.threshold == spec.DEFAULT_THRESHOLD == 35
    # --features orb takes the defaults of cornerpipe.features: ORB's.
    fill_detection_defaults(orb_args := build_parser().parse_args(["detect"]), orb=True)
    features_defaults = inspect.signature(cornerpipe.features).parameters["threshold"].default
    assert (orb_args.threshold, orb_args.preset) == (features_defaults, "opencv") == (20, "opencv")
    for function in (cornerpipe.detect, cornerpipe.corner_maps, cornerpipe.simulate,
                     spec.resolve_params):
        assert inspect.signature(function).parameters["threshold"].default == cli_default
    assert cornerpipe.detect(COINS) == cornerpipe.detect(COINS, 35)
    assert cornerpipe.detect(COINS, preset="opencv") == cornerpipe.detect(COINS, 35,
                                                                            preset="opencv")
    assert cornerpipe.corner_maps(COINS).equals(cornerpipe.corner_maps(COINS, 35))
    assert spec.resolve_params(preset="opencv") == spec.resolve_params(35, "opencv")
    # A DetectorParams still stands for every parameter, the threshold included.
    params = spec.resolve_params(20, "opencv")
    assert cornerpipe.detect(COINS, params) == cornerpipe.detect(COINS, 20, preset="opencv")
    assert cornerpipe.detect(COINS, threshold=params).params is params


# --- strongest first ---------------------------------------------------------------------------

def test_max_corners_and_strongest_give_the_strongest_first_ties_in_raster_order():
    every = cornerpipe.detect(COINS, 20, nms=0)
    assert len(np.unique(every.score)) < len(every)   # ties to break
    expected = sorted(every, key=lambda c: (-c.score, c.y, c.x))
    assert list(every.strongest()) == expected
    for count in (1, 7, len(every) // 2, len(every), len(every) + 5):
        best = cornerpipe.detect(COINS, 20, nms=0, max_corners=count)
        assert list(best) == expected[:count]
        assert best == every.strongest(count)
        # ... and put back in raster order, they are the best ones as a detector lists them.
        raster = best.in_raster_order()
        assert list(zip(raster.y, raster.x)) == sorted(zip(best.y, best.x))
        assert set(raster) <= set(every)
    assert every.strongest().in_raster_order() == every
    # Ties go by raster order whatever order the corners come in.
    shuffled = every[np.random.default_rng(1).permutation(len(every))]
    assert shuffled.strongest(9) == every.strongest(9)


def test_max_corners_on_the_command_line_writes_the_strongest_first(capsys, tmp_path):
    path = save(tmp_path / "coins.png", COINS)
    status, _, _ = run(capsys, "detect", path, "-t", "20", "--max-corners", "6",
                       "--json", tmp_path / "c.json", "--csv", tmp_path / "c.csv")
    assert status == 0
    [record] = json.loads((tmp_path / "c.json").read_text())["images"]
    expected = [c._asdict() for c in cornerpipe.detect(COINS, 20).strongest(6)]
    assert record["corners"] == expected
    assert [c["score"] for c in expected] == sorted((c["score"] for c in expected),
                                                    reverse=True)
    rows = (tmp_path / "c.csv").read_text().splitlines()[1:]
    assert rows == [f"{path},{c['x']},{c['y']},{c['score']}" for c in expected]
    with pytest.raises(SystemExit):
        run(capsys, "detect", "--help")
    assert "written strongest first" in " ".join(capsys.readouterr().out.split())


# --- mask= -------------------------------------------------------------------------------------

def test_mask_keeps_the_corners_opencv_keeps():
    mask = random_mask(COINS.shape).astype(np.uint8) * 7   # any non-zero value keeps
    expected = opencv_keypoints(COINS, 20, mask=mask)
    assert 10 < len(expected) < len(opencv_keypoints(COINS, 20))
    for backend in BACKENDS:
        for given in (mask, mask != 0):
            corners = cornerpipe.detect(COINS, 20, preset="opencv", backend=backend,
                                        mask=given)
            assert points(corners) == expected, backend
            maps = cornerpipe.corner_maps(COINS, 20, preset="opencv", backend=backend,
                                          mask=given)
            assert maps.corners() == corners
    # After NMS, as OpenCV: the mask cleared before NMS would have let suppressed corners in.
    whole = cornerpipe.corner_maps(COINS, 20, preset="opencv")
    masked_first = spec.non_max_suppression(np.where(mask, whole.score, 0),
                                            whole.candidate & (mask != 0), 3, "suppress")
    assert points(whole.within(mask).corners()) == expected
    assert np.count_nonzero(masked_first) > len(expected)
    # The maps NMS worked on are the whole image's; only the corners are masked.
    assert maps.candidate.sum() == whole.candidate.sum() and maps.score.sum() == whole.score.sum()
    # The mask comes before max_corners: the strongest corners inside it.
    best = cornerpipe.detect(COINS, 20, preset="opencv", mask=mask, max_corners=5)
    assert best == cornerpipe.detect(COINS, 20, preset="opencv").within(mask).strongest(5)


@pytest.mark.parametrize("mask, reason", [
    (np.ones((48, 63), bool), "must have the image's size, 64 x 48 (width x height), not 63 x 48"),
    (np.ones((48, 64), np.int32), "must be a bool or uint8 array, not an array of dtype int32"),
    (np.ones((48, 64), np.float64), "must be a bool or uint8 array, not an array of dtype "
                                    "float64"),
    (np.ones((48, 64, 1), bool), "must be 2-D (height, width) like the image, not 3-D with "
                                 "shape (48, 64, 1)"),
    ([[1] * 64] * 48, "must be a bool or uint8 array, not list"),
])
def test_a_bad_mask_is_one_parameter_error_naming_mask(mask, reason):
    for function in (cornerpipe.detect, cornerpipe.corner_maps, cornerpipe.simulate):
        with pytest.raises(spec.ParameterError, match=f"^{re.escape('mask ' + reason)}$") as caught:
            function(COINS, mask=mask)
        assert caught.value.parameter == "mask" and "\n" not in str(caught.value)


def test_simulate_applies_the_mask_to_the_processors_keypoints():
    image = gray_image("coins")[200:224, 200:232]
    mask = random_mask(image.shape, seed=2)
    run = cornerpipe.simulate(image, 20, preset="opencv", simulator="amaranth", mask=mask)
    expected = cornerpipe.detect(image, 20, preset="opencv", mask=mask)
    assert 0 < len(expected) < len(cornerpipe.detect(image, 20, preset="opencv"))
    assert run.corners == expected
    assert run.maps.equals(cornerpipe.corner_maps(image, 20, preset="opencv", mask=mask))


def test_mask_on_the_command_line(capsys, tmp_path):
    path = save(tmp_path / "coins.png", COINS)
    mask = random_mask(COINS.shape)
    mask_path = save(tmp_path / "mask.png", (mask * 255).astype(np.uint8))
    status, _, err = run(capsys, "detect", path, "--mask", mask_path, "-t", "20",
                         "--json", tmp_path / "c.json")
    assert status == 0 and err == []
    [record] = json.loads((tmp_path / "c.json").read_text())["images"]
    assert record["corners"] == cornerpipe.detect(COINS, 20, mask=mask).to_dict()["corners"]
    # A mask of another size than an image's: one line for that image.
    small = save(tmp_path / "small.png", np.ones((24, 32), np.uint8))
    for command in ("detect", "simulate"):
        status, _, err = run(capsys, command, path, "--mask", small)
        # (The status of a per-image problem, 2 today: issue 29 makes it 1.)
        assert status in (1, 2) and only_error(err) == (
            f"{path}: --mask must have the image's size, 64 x 48 (width x height), not "
            "32 x 24"), command
    # A mask that cannot be read: one line, before any output is written.
    status, _, err = run(capsys, "detect", path, "--mask", tmp_path / "none.png",
                         "--json", tmp_path / "new.json")
    assert status == 2 and only_error(err) == f"--mask {tmp_path / 'none.png'}: no such file"
    assert not (tmp_path / "new.json").exists()


def test_mask_on_the_simulate_command_line(capsys, tmp_path):
    image = gray_image("coins")[200:224, 200:232]
    mask = random_mask(image.shape, seed=2)
    path = save(tmp_path / "coins.png", image)
    mask_path = save(tmp_path / "mask.png", mask.astype(np.uint8))
    status, out, err = run(capsys, "simulate", path, "--mask", mask_path, "-t", "20",
                           "--preset", "opencv", "--simulator", "amaranth",
                           "--json", tmp_path / "c.json")
    assert status == 0 and err == [] and "matches the golden model on every pixel" in out
    [record] = json.loads((tmp_path / "c.json").read_text())["images"]
    expected = cornerpipe.detect(image, 20, preset="opencv", mask=mask)
    assert record["corners"] == expected.to_dict()["corners"]


# --- repr --------------------------------------------------------------------------------------

def test_repr_is_one_short_line(tmp_path):
    corners = cornerpipe.detect(gray_image("camera"))
    assert len(corners) > 500
    described = "preset kraft2008, t=35, n=9, score sad, nms 5x5 keep ties"
    assert repr(corners) == f"Corners({len(corners)} corners, 512 x 512, {described})"
    assert repr(corners[:1]) == f"Corners(1 corner, 512 x 512, {described})"
    maps = cornerpipe.corner_maps(gray_image("camera"))
    assert repr(maps) == (f"CornerMaps(512 x 512, {int(maps.candidate.sum())} candidates, "
                          f"{len(corners)} corners, {described})")
    (tmp_path / "c.csv").write_text("image,x,y,score\ncamera,3,4,5\ncamera,6,7,8\n")
    [read] = cornerpipe.read_corners(tmp_path / "c.csv").values()
    assert repr(read) == "Corners(2 corners)"   # a CSV has no sizes or parameters
