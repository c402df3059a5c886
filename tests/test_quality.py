"""``cornerpipe evaluate`` and its parts: the scores against a plain reading of their
definition, the pair folders it reads, and a whole report on tiny pictures."""

import json

import numpy as np
import pytest
import skimage.data
from PIL import Image

from cornerpipe.quality import folder_pairs, opencv_doc_pairs, score_pair
from cornerpipe.quality.metrics import coverage, project
from cornerpipe.quality.pairs import parse_families
from cornerpipe.spec import ParameterError
from support import only_error, run


def naive_repeatability(a, b, homography, shape, epsilon, margin):
    """Repeatability read straight from its definition: every pair of points compared."""
    height, width = shape
    inverse = np.linalg.inv(homography)

    def seen(point, there):
        image = project(there, [point])[0]
        return all(margin <= value <= limit - 1 - margin
                   for value, limit in ((point[0], width), (point[1], height),
                                        (image[0], width), (image[1], height)))

    repeated = counted = 0
    for own, other, there in ((a, b, homography), (b, a, inverse)):
        others = [point for point in other if seen(point, np.linalg.inv(there))]
        for point in own:
            if seen(point, there):
                counted += 1
                image = project(there, [point])[0]
                repeated += any(np.hypot(*(image - np.asarray(target))) <= epsilon
                                for target in others)
    return repeated / counted


def test_repeatability_is_its_definition():
    rng = np.random.default_rng(5)
    angle = np.deg2rad(20)
    homography = np.array([[np.cos(angle), -np.sin(angle), 30],
                           [np.sin(angle), np.cos(angle), -10], [1e-4, 0, 1]])
    a = rng.uniform(0, 120, size=(60, 2))
    b = np.vstack([project(homography, a[:40]) + rng.normal(0, 1.5, size=(40, 2)),
                   rng.uniform(0, 120, size=(25, 2))])
    scores = score_pair(a, b, homography, (120, 120), (120, 120), (1, 2, 3), margin=6)
    for epsilon in (1, 2, 3):
        assert scores.repeatability[epsilon] == pytest.approx(
            naive_repeatability(a, b, homography, (120, 120), epsilon, 6))
    assert 0 < scores.repeatability[1] < scores.repeatability[3] < 1


def test_a_shift_is_repeated_within_its_length_only():
    a = np.array([[20.0, 20.0], [40.0, 30.0], [60.0, 70.0]])
    scores = score_pair(a, a + [1.5, 0], np.eye(3), (100, 100), (100, 100), (1, 2), margin=0)
    assert scores.repeatability == {1: 0.0, 2: 1.0}
    assert scores.localisation == {1: None, 2: pytest.approx(1.5)}
    assert scores.counted == 6
    # A point that the other picture cannot see is not counted.
    assert score_pair(a, a, np.eye(3), (100, 100), (100, 100), (1,), margin=25).counted == 4


def test_coverage_counts_the_cells_holding_a_point():
    points = [[0, 0], [31, 31], [32, 0], [99, 99]]
    # 100 x 100 in 32 px cells is 4 x 4 cells (the last ones 4 px); 3 of the 16 hold a point.
    assert coverage(points, (100, 100)) == 3 / 16
    assert coverage([], (100, 100)) == 0.0


def save(path, pixels):
    Image.fromarray(pixels).save(path)
    return path


def test_pair_folders_in_the_oxford_hpatches_and_opencv_doc_layouts(tmp_path):
    pixels = skimage.data.camera()[:64, :64]
    shift = "1 0 3\n0 1 -2\n0 0 1\n"
    oxford, hpatches, doc = (tmp_path / name for name in ("graf", "v_wall", "doc"))
    for folder in (oxford, hpatches, doc):
        folder.mkdir()
    for index in (1, 2, 3):
        save(oxford / f"img{index}.ppm", pixels)
        save(hpatches / f"{index}.ppm", pixels)
    (oxford / "H1to3p").write_text(shift)
    (hpatches / "H_1_2").write_text(shift)
    (hpatches / "H_1_3").write_text(shift)
    assert [pair.level for pair in folder_pairs(oxford)] == ["graf 1-3"]
    pairs = list(folder_pairs(hpatches))
    assert [pair.level for pair in pairs] == ["v_wall 1-2", "v_wall 1-3"]
    assert np.array_equal(pairs[0].homography, [[1, 0, 3], [0, 1, -2], [0, 0, 1]])
    assert np.array_equal(pairs[0].b, pixels)
    save(doc / "graf1.png", pixels)
    save(doc / "graf3.png", pixels)
    (doc / "H1to3p.xml").write_text('<?xml version="1.0"?><opencv_storage><H13 type_id='
                                    '"opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>'
                                    f"<data>{shift}</data></H13></opencv_storage>")
    pair, = opencv_doc_pairs(doc)
    assert pair.level == "graf 1-3" and pair.homography[0, 2] == 3
    assert list(opencv_doc_pairs(tmp_path)) == []
    with pytest.raises(ParameterError, match="holds no pair in the Oxford"):
        list(folder_pairs(tmp_path))


def test_configurations_name_what_they_add():
    from cornerpipe.quality.detectors import configuration
    assert configuration("opencv+gauss5+harris+grid+fallback").options == {
        "preset": "opencv", "prefilter": "gauss5", "rank": "harris", "grid": True,
        "fallback": True}
    for name in ("opencv+fallback", "opencv+grid+grid", "opencv+harris+harris"):
        with pytest.raises(ParameterError, match="or is given twice"):
            configuration(name)


def test_families_and_their_levels():
    assert parse_families("rotation:0:90,light:1.0/40") == {"rotation": (0, 90),
                                                            "light": ("1.0/40",)}
    assert parse_families("none") == {}
    assert parse_families("blur")["blur"][0] == 0.5
    with pytest.raises(ParameterError, match="'twist' is not one of rotation"):
        parse_families("twist")
    with pytest.raises(ParameterError, match="gain/offset"):
        parse_families("light:bright")


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    """A report on two 128 x 128 crops: (its Markdown, its JSON document)."""
    folder = tmp_path_factory.mktemp("evaluate")
    images = [save(folder / "camera.png", skimage.data.camera()[100:228, 200:328]),
              save(folder / "coins.png", skimage.data.coins()[50:178, 100:228])]
    output = folder / "docs" / "quality.md"
    with pytest.MonkeyPatch().context():
        from cornerpipe.cli import main
        status = main(["evaluate", "--images", *map(str, images), "--no-opencv-doc",
                       "--families", "rotation:0:30,noise:0:8", "--configurations",
                       "kraft2008,opencv", "--references", "cv2-fast,orb-1", "--counts",
                       "50,100", "--epsilons", "1,2", "--margin", "8", "--jobs", "2",
                       "--quiet", "--output", str(output)])
    assert status == 0
    return output, json.loads(output.with_suffix(".json").read_text())


def test_a_report_writes_its_tables_json_and_plots(tiny_report):
    output, document = tiny_report
    text = output.read_text()
    assert "do not edit this file by hand" in text and "| opencv |" in text
    assert "## For trackers" in text and "![repeatability against each warp](quality.png)" \
        in text
    assert output.with_suffix(".png").stat().st_size > 1000
    assert document["settings"]["counts"] == [50, 100]
    assert {row["detector"] for row in document["rows"]} == {"kraft2008", "opencv",
                                                             "cv2-fast", "orb-1"}
    assert document["summary"]["best"]["rotation"] in ("kraft2008", "opencv")
    # ORB has descriptors: its matching score and homography success rate are measured.
    orb = next(row for row in document["rows"] if row["detector"] == "orb-1"
               and row["level"] == 30)["counts"]["100"]
    assert 0 < orb["matching_score"]["2.0"] <= 1 and 0 <= orb["homography_success"] <= 1
    assert "## Matching (N = 100, epsilon = 2.0 px)" in text


def test_unchanged_pictures_repeat_every_keypoint_and_opencv_equals_cv2_fast(tiny_report):
    _, document = tiny_report
    rows = {(row["family"], row["level"], row["detector"]): row for row in document["rows"]}
    for (family, level, detector), row in rows.items():
        figures = row["counts"]
        if level == 0:
            assert all(figures[count]["repeatability"][epsilon] == 1.0
                       for count in figures for epsilon in figures[count]["repeatability"])
        # The opencv preset is OpenCV's FAST, corner for corner: the same figures.
        if detector == "opencv":
            assert figures == rows[family, level, "cv2-fast"]["counts"]
    assert rows["rotation", 30, "opencv"]["counts"]["100"]["repeatability"]["2.0"] < 1


@pytest.mark.parametrize("argv, message", [
    (["--counts", "0"], "argument --counts: expected a positive integer, not '0'"),
    (["--counts", "5,5"], "argument --counts: expected distinct values"),
    (["--configurations", "sobel"], "--configurations 'sobel' must start with a preset"),
    (["--configurations", "opencv+gauss9"], "'gauss9' is not a prefilter"),
    (["--references", "surf"], "--references 'surf' is not one of cv2-fast"),
    (["--families", "twist"], "--families 'twist' is not one of rotation"),
    (["--configurations", "none", "--references", "none"], "nothing to evaluate"),
])
def test_bad_evaluate_option_is_one_error_line(capsys, tmp_path, argv, message):
    status, _, err = run(capsys, "evaluate", "--output", tmp_path / "q.md", *argv)
    assert status == 2
    assert message in only_error(err)
    assert not (tmp_path / "q.md").exists()
