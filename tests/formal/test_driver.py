"""The driver's .sby and its parameter checks (no tools run here)."""

import pytest

from cornerpipe.formal.driver import ENGINE, ENGINE_NOT_UNROLLED, sby_text


def test_sby_text_names_mode_depth_engine_and_design():
    text = sby_text("prove", 7, 60)
    assert "mode prove\ndepth 7\ntimeout 60\n" in text
    assert f"[engines]\n{ENGINE}\n" in text
    assert "read_rtlil top.il\nprep -top top\n" in text
    assert f"[engines]\n{ENGINE_NOT_UNROLLED}\n" in sby_text("bmc", 7, 60,
                                                            engine=ENGINE_NOT_UNROLLED)


@pytest.mark.parametrize(("mode", "depth", "message"), [
    ("cover", 3, "mode must be one of prove, bmc, not 'cover'"),
    ("bmc", 0, "depth must be a positive integer, not 0"),
    ("bmc", True, "depth must be a positive integer, not True"),
])
def test_sby_text_rejects_bad_parameters(mode, depth, message):
    with pytest.raises(ValueError) as error:
        sby_text(mode, depth, 60)
    assert str(error.value) == message


def test_sby_text_cuts_the_design_to_the_cone_when_asked():
    text = sby_text("bmc", 7, 60, cone=True)
    assert ("read_rtlil top.il\nprep -flatten -top top\nmemory_map\nopt -fast -keepdc\n"
            "splitcells\nopt_clean\n\n") in text
