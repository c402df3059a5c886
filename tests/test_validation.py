"""Bad input to the API (SPEC.md, "Input" and the parameter ranges): the exception type and a
message that names the parameter and the value received. A parameter's bad value, of the wrong
type or out of range, is a ParameterError (a ValueError that names the parameter); a TypeError
is an image that is no array of bytes."""

import re

import numpy as np
import pytest

import cornerpipe
from cornerpipe.spec import ParameterError, check_integer, resolve_options, resolve_params

GOOD = np.full((8, 9), 100, dtype=np.uint8)
API = [cornerpipe.detect, cornerpipe.corner_maps]


def raises(function, kind, message, *args, **kwargs):
    with pytest.raises(kind) as caught:
        function(*args, **kwargs)
    assert type(caught.value) is kind
    assert str(caught.value) == message
    if kind is ParameterError:
        assert message.startswith(f"{caught.value.parameter} ")
    return caught.value


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value", [256, -1, 300, 1000, -255])
def test_threshold_out_of_range(function, value):
    raises(function, ParameterError, f"threshold must be an integer in 0..255, not {value}",
           GOOD, value)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value, shown", [(3.5, "3.5"), (35.0, "35.0"), ("35", "'35'"),
                                          (None, "None"), (True, "True"), ([35], "[35]")])
def test_threshold_not_an_integer(function, value, shown):
    raises(function, ParameterError, f"threshold must be an integer in 0..255, not {shown}",
           GOOD, value)


@pytest.mark.parametrize("value", [0, 255, np.uint8(35), np.int64(200)])
def test_threshold_edges_and_numpy_integers_are_accepted(value):
    assert cornerpipe.detect(GOOD, value).params.threshold == int(value)
    assert type(cornerpipe.detect(GOOD, value).params.threshold) is int


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value", [8, 17, 0, -9, 32])
def test_arc_length_out_of_range(function, value):
    raises(function, ParameterError, f"arc_length must be an integer in 9..16, not {value}",
           GOOD, 20, arc_length=value)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value, shown", [(9.0, "9.0"), ("9", "'9'"), (False, "False")])
def test_arc_length_not_an_integer(function, value, shown):
    raises(function, ParameterError, f"arc_length must be an integer in 9..16, not {shown}",
           GOOD, 20, arc_length=value)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value", ["foo", "SAD", "max_threshold", ""])
def test_unknown_score(function, value):
    raises(function, ParameterError, f"score must be one of sad, max-threshold, not {value!r}",
           GOOD, 20, score=value)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value", ["foo", "OpenCV", "", None, 3])
def test_unknown_preset(function, value):
    raises(function, ParameterError, f"preset must be one of kraft2008, opencv, not {value!r}",
           GOOD, 20, preset=value)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value", [4, 1, 2, 7, -3, True, 3.0, "3"])
def test_nms_not_0_3_5(function, value):
    raises(function, ParameterError, f"nms must be one of 0, 3, 5, not {value!r}",
           GOOD, 20, nms=value)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value", ["foo", "Keep", "", 1])
def test_nms_ties_not_keep_or_suppress(function, value):
    raises(function, ParameterError, f"nms_ties must be one of keep, suppress, not {value!r}",
           GOOD, 20, nms_ties=value)


@pytest.mark.parametrize("function", API)
def test_unknown_backend(function):
    raises(function, ParameterError, "backend must be one of cpu, reference, not 'gpu'",
           GOOD, 20, backend="gpu")


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("shape", [(8, 9, 3), (81,), (1, 8, 9), ()])
def test_image_not_2d(function, shape):
    image = np.zeros(shape, dtype=np.uint8)
    raises(function, ValueError, f"image must be 2-D (height, width), not {len(shape)}-D with "
           f"shape {shape}", image, 20)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.int16, np.uint16, np.int8,
                                   np.int64, bool])
def test_image_not_uint8(function, dtype):
    image = np.zeros((8, 9), dtype=dtype)
    raises(function, TypeError, f"image must have dtype uint8, not {image.dtype}", image, 20)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("height, width", [(6, 7), (7, 6), (6, 6), (1, 100), (100, 1), (0, 0)])
def test_image_smaller_than_7x7(function, height, width):
    image = np.zeros((height, width), dtype=np.uint8)
    raises(function, ValueError, f"image must be at least 7 x 7 pixels, not {width} x {height} "
           "(width x height)", image, 20)


@pytest.mark.parametrize("function", API)
@pytest.mark.parametrize("value, kind", [(GOOD.tolist(), "list"), (None, "NoneType"),
                                         ("image.png", "str"), (b"\0" * 64, "bytes")])
def test_image_not_an_array(function, value, kind):
    raises(function, TypeError, f"image must be a numpy array, not {kind}", value, 20)


def test_pillow_image_is_not_an_array():
    from PIL import Image
    raises(cornerpipe.detect, TypeError, "image must be a numpy array, not Image",
           Image.fromarray(GOOD), 20)


def test_messages_name_the_parameter_and_the_value():
    # The same requirement stated loosely, for the cases above that build the message with
    # f-strings: the parameter's name and the received value both appear.
    cases = [({"threshold": 999}, "threshold", "999"), ({"arc_length": 42}, "arc_length", "42"),
             ({"score": "zz"}, "score", "'zz'"), ({"preset": "zz"}, "preset", "'zz'"),
             ({"nms": 4}, "nms", "4"), ({"nms_ties": "zz"}, "nms_ties", "'zz'")]
    for kwargs, name, shown in cases:
        arguments = {"threshold": 20, **kwargs}
        with pytest.raises(ValueError, match=rf"^{name} .* not {re.escape(shown)}$"):
            cornerpipe.detect(GOOD, arguments.pop("threshold"), **arguments)


def test_threshold_zero_with_bad_image_names_the_image():
    # Parameters are fine, so the image is what is blamed.
    with pytest.raises(TypeError, match="^image must have dtype uint8, not float64$"):
        cornerpipe.detect(np.zeros((8, 8)), 0)


@pytest.mark.parametrize("make", [
    lambda a: a[::-1, ::-1],        # negative strides
    lambda a: np.asfortranarray(a),  # column-major
    lambda a: a[:, 2:],              # a non-contiguous view
    lambda a: np.array(a, copy=True).view(np.uint8),
])
def test_any_uint8_layout_is_accepted_and_gives_the_same_result(make):
    rng = np.random.default_rng(7)
    base = rng.integers(0, 256, (30, 34), dtype=np.uint8)
    view = make(base)
    readonly = np.array(view)
    readonly.setflags(write=False)
    expected = cornerpipe.corner_maps(np.ascontiguousarray(view), 10)
    assert expected.candidate.any()
    assert cornerpipe.corner_maps(view, 10).equals(expected)
    assert cornerpipe.corner_maps(readonly, 10).equals(expected)
    assert np.array_equal(view, make(base))  # the input was not modified


@pytest.mark.parametrize("name, value", [("threshold", True), ("threshold", 35.0),
                                         ("arc_length", False), ("arc_length", 9.0),
                                         ("nms", True), ("nms", 3.0)])
def test_one_rule_for_integers_of_the_wrong_type(name, value):
    """A bool or a float is as wrong as an integer out of range, for every integer parameter:
    the same ParameterError (arc_length=False was a TypeError and nms=True a ValueError)."""
    arguments = {"threshold": 20, name: value}
    with pytest.raises(ParameterError) as caught:
        cornerpipe.detect(GOOD, arguments.pop("threshold"), **arguments)
    assert caught.value.parameter == name and caught.value.reason.endswith(f"not {value!r}")


def test_check_integer():
    assert check_integer("n", np.int64(7), least=1) == 7
    assert type(check_integer("n", np.uint8(7), least=1)) is int
    with pytest.raises(ParameterError, match=r"^n must be a positive integer, not 0$"):
        check_integer("n", 0, least=1)
    with pytest.raises(ParameterError, match=r"^n must be an integer of at least 2, not 1$"):
        check_integer("n", 1, least=2)
    with pytest.raises(ParameterError, match=r"^n must be a count or None, not '3'$"):
        check_integer("n", "3", least=1, expected="a count or None")


def test_a_parameter_error_words_the_parameters_it_names_as_the_caller_does():
    error = ParameterError("max_width", "must be a multiple of {lanes} (4), not 30",
                           mentions=("lanes",))
    assert str(error) == "max_width must be a multiple of lanes (4), not 30"
    spelled = error.worded(lambda name: "--" + name.replace("_", "-"))
    assert spelled == "--max-width must be a multiple of --lanes (4), not 30"
    assert isinstance(error, ValueError)


def test_checked_parameters_are_passed_down_as_they_are():
    params = resolve_params(20, "opencv", nms=5)
    assert resolve_params(params) is params
    assert resolve_options(params.options) is params.options
    expected = cornerpipe.detect(GOOD, 20, preset="opencv", nms=5)
    assert cornerpipe.detect(GOOD, params) == expected
    assert cornerpipe.corner_maps(GOOD, params).equals(
        cornerpipe.corner_maps(GOOD, 20, preset="opencv", nms=5))
    with pytest.raises(TypeError, match="give it alone"):
        cornerpipe.detect(GOOD, params, nms=3)
    with pytest.raises(TypeError, match="give it alone"):
        cornerpipe.detect(GOOD, params, preset="opencv")
