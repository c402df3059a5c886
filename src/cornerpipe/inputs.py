"""What the command line's image arguments name: files, folders, glob patterns, standard input,
and the frames of animated pictures, multi-page TIFFs and videos.

:func:`expand` turns the arguments into :class:`Source` objects, each of which knows how many
images it gives and their names without reading them; :meth:`Source.items` gives them one by
one as :class:`Item` objects, small and picklable, which :func:`load` turns into pixels where
the work is done (a thread, or a Dask worker). Only a video is decoded where the items are
made, as its frames come one after the other.
"""

import glob
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from .images import (
    ImageError,
    InputImage,
    default_image,
    frame_count,
    is_video,
    read_image,
    video_frame_count,
    video_frames,
)
from .spec import ParameterError

__all__ = ["Source", "Item", "expand", "load", "parse_frames", "STDIN_NAME"]

STDIN_NAME = "stdin"
_GLOB_CHARACTERS = set("*?[")


@dataclass(frozen=True, eq=False)
class Item:
    """One image to detect corners in: a frame of a file (or of standard input's bytes), or
    the pixels of a decoded video frame."""
    name: str
    path: str | None = None
    data: bytes | None = None
    frame: int | None = None
    pixels: np.ndarray | None = None
    problem: str | None = None     # why the argument it comes from gives no image


@dataclass(frozen=True, eq=False)
class Source:
    """An input file, standard input or the built-in default, and the frames taken from it."""
    name: str
    kind: str                       # "default", "picture", "frames", "video" or "problem"
    path: Path | None = None
    data: bytes | None = None
    indices: range = range(1)
    problem: str | None = None

    @property
    def count(self):
        return len(self.indices)

    def names(self):
        if self.kind in ("default", "picture", "problem"):
            yield self.name
        else:
            for index in self.indices:
                yield f"{self.name}#{index}"

    def items(self):
        if self.kind == "problem":
            yield Item(self.name, problem=self.problem)
        elif self.kind == "default":
            yield Item(self.name)
        elif self.kind == "picture":
            yield Item(self.name, path=None if self.path is None else str(self.path),
                       data=self.data)
        elif self.kind == "frames":
            for index in self.indices:
                yield Item(f"{self.name}#{index}", path=None if self.path is None
                           else str(self.path), data=self.data, frame=index)
        else:
            for index, pixels in video_frames(self.path, self.indices):
                yield Item(f"{self.name}#{index}", pixels=pixels)


def load(item, from_16_bit=None):
    """The :class:`InputImage` of an :class:`Item`; raises ImageError."""
    if item.problem is not None:
        raise ImageError(item.problem)
    if item.pixels is not None:
        return InputImage(item.name, item.pixels)
    if item.path is None and item.data is None:
        return default_image()
    return read_image(item.data if item.data is not None else item.path, name=item.name,
                      frame=item.frame, from_16_bit=from_16_bit)


def parse_frames(text):
    """``START:STOP:STEP`` (each part optional, like a Python slice; one number is one frame)
    as a slice; raises ValueError with what was expected."""
    parts = text.split(":")
    expected = (f"expected START:STOP:STEP with non-negative integers (STEP at least 1), not "
                f"{text!r}")
    if len(parts) > 3:
        raise ValueError(expected)
    try:
        numbers = [None if part == "" else int(part) for part in parts]
    except ValueError:
        raise ValueError(expected) from None
    if any(number is not None and number < 0 for number in numbers) or (
            len(numbers) == 3 and numbers[2] == 0):
        raise ValueError(expected)
    if len(numbers) == 1:
        if numbers[0] is None:
            raise ValueError(expected)
        return slice(numbers[0], numbers[0] + 1)
    return slice(*numbers)


def _is_input_file(path):
    extension = path.suffix.lower()
    return path.is_file() and (extension in Image.registered_extensions() or is_video(path))


def _folder(path, recursive):
    found = path.rglob("*") if recursive else path.iterdir()
    return sorted(file for file in found if _is_input_file(file))


def _slice_text(frames):
    """``frames`` (a slice) as --frames would give it: ``10:``, ``::5``, ``3``."""
    start, stop, step = frames.start, frames.stop, frames.step
    if step is None and start is not None and stop == start + 1:
        return str(start)
    text = f"{'' if start is None else start}:{'' if stop is None else stop}"
    return text if step is None else f"{text}:{step}"


def _chosen(name, count, frames):
    """The indices that ``frames`` (a slice, or None for all) chooses of ``name``'s ``count``
    frames; ParameterError if it names none, or one past the last frame."""
    if frames is None:
        return range(count)
    start = frames.start or 0
    named = range(start, frames.stop, frames.step or 1) if frames.stop is not None else None
    if named is not None and not named:
        raise ParameterError("frames", f"{_slice_text(frames)} names no frame")
    if (start if named is None else named[-1]) >= count:   # START: is every frame from START
        span = f" (0 to {count - 1})" if count else ""
        raise ParameterError("frames", f"{_slice_text(frames)} is outside {name}, which has "
                                       f"{count} frames{span}")
    return range(count)[frames]


def _file_source(path, frames):
    name = str(path)
    if is_video(path):
        return Source(name, "video", path=path,
                      indices=_chosen(name, video_frame_count(path), frames))
    count = frame_count(path)
    if count > 1:
        return Source(name, "frames", path=path, indices=_chosen(name, count, frames))
    return Source(name, "picture", path=path)


def expand(arguments, *, recursive=False, frames=None, stdin=None):
    """The :class:`Source` objects the command-line ``arguments`` name, in order; an argument
    that names no image (no such file, a folder without pictures, a pattern that matches no
    file) gives a source of kind "problem" that says why, in its place.

    A folder gives its pictures and videos (those with an extension Pillow or PyAV reads),
    sorted by name, and with ``recursive`` those of its subfolders too; an argument that is
    no file but holds ``*``, ``?`` or ``[`` is a glob pattern (``**`` spans folders); ``-``
    is a picture on ``stdin`` (a binary file). ``frames`` (a slice) chooses the frames of
    videos and of pictures with several frames or pages; one that names no frame, or one past
    the last of such a file, raises :class:`~cornerpipe.spec.ParameterError` (``frames``).
    No arguments: the built-in default.
    """
    if not arguments:
        return [Source("camera", "default")]
    sources = []

    def problem(argument, message):
        sources.append(Source(argument, "problem", problem=message))

    def add_file(path):
        if not path.exists():
            problem(str(path), f"{path}: no such file")
            return
        try:
            sources.append(_file_source(path, frames))
        except ImageError as error:
            problem(str(path), str(error))

    for argument in arguments:
        path = Path(argument)
        if argument == "-":
            if stdin is None or stdin.isatty():
                problem("-", "-: standard input is a terminal, not a picture; pipe one in "
                                "(cornerpipe detect - < picture.png)")
                continue
            data = stdin.read()
            count = frame_count(data)
            sources.append(Source(STDIN_NAME, "frames", data=data,
                                  indices=_chosen(STDIN_NAME, count, frames))
                           if count > 1 else Source(STDIN_NAME, "picture", data=data))
        elif path.is_dir():
            files = _folder(path, recursive)
            if not files:
                subfolders = any(child.is_dir() for child in path.iterdir())
                hint = " (it has subfolders: --recursive looks in them)" if (
                    subfolders and not recursive) else ""
                problem(argument, f"{argument}: is a directory with no pictures or videos in "
                                  f"it{hint}")
            for file in files:
                add_file(file)
        elif not path.exists() and _GLOB_CHARACTERS & set(argument):
            matches = sorted(Path(match) for match in glob.glob(argument, recursive=True))
            files = [match for match in matches if match.is_file()]
            if not files:
                problem(argument, f"{argument}: no file matches this pattern")
            for file in files:
                add_file(file)
        else:
            add_file(path)   # an unreadable file is reported when it is read
    return sources
