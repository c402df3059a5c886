"""Reading pictures the way the spec says (every frame, EXIF orientation, 16-bit only when told
how), video frames through PyAV, the built-in default image, and corner overlays."""

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageOps, UnidentifiedImageError

from .extras import need
from .spec import ParameterError, check_image

__all__ = ["InputImage", "ImageError", "FROM_16_BIT", "VIDEO_EXTENSIONS", "load_image",
           "read_image", "frame_count", "is_video", "video_frame_count", "video_frames",
           "default_image", "write_overlay"]

DEFAULT_IMAGE_NAME = "camera"
#: How a 16-bit picture becomes 8-bit, when the caller says so: its high byte (``v >> 8``), or
#: its own range stretched to 0..255 (``round((v - min) * 255 / (max - min))``).
FROM_16_BIT = ("high-byte", "scale")
#: Files read through PyAV (FFmpeg) as videos rather than through Pillow as pictures.
VIDEO_EXTENSIONS = frozenset({".mp4", ".m4v", ".mkv", ".mov", ".avi", ".webm", ".mpg",
                              ".mpeg", ".ogv", ".flv", ".wmv", ".ts"})

# Pillow modes of 16-bit gray samples; "I" (32-bit) is taken as 16-bit when its values fit.
_16_BIT_MODES = {"I;16", "I;16B", "I;16L", "I;16N", "I;16S"}
_DEEPER_MODES = {"F", "I;32", "I;32B"}


def _deep_colour(image):
    """"16-bit RGB" and the like for files with 16-bit colour samples, else "".

    Pillow opens 16-bit colour PNG and TIFF files as 8-bit RGB(A), keeping the high byte of
    each sample; only the raw mode of the not yet loaded tiles (``"RGB;16B"``, ``"LA;16L"``)
    still tells. (BMP's 16-bit-per-pixel ``"BGR;16"`` has 5-6 bits per sample and is fine.)
    """
    for tile in getattr(image, "tile", None) or ():
        args = tile[3] if len(tile) > 3 else None
        rawmode = args if isinstance(args, str) else (
            args[0] if isinstance(args, tuple) and args else None)
        if isinstance(rawmode, str) and rawmode[-4:] in (";16B", ";16L", ";16N"):
            return f"16-bit {rawmode.split(';')[0]}"
    return ""


class ImageError(ParameterError):
    """A file that cannot be used as a detector input; the message names the problem, and
    the parameter that would let the file be read (``from_16_bit``) as one of its
    ``mentions``, for the caller to name its own way (:meth:`~ParameterError.worded`)."""

    def __init__(self, message, mentions=()):
        super().__init__(None, message, mentions)
        self.args = (message, tuple(mentions))   # what pickling calls __init__ with


@dataclass(frozen=True)
class InputImage:
    name: str
    pixels: np.ndarray
    note: str = ""  # what was done to the file to get upright 8-bit gray, if anything


def _open(source):
    return Image.open(io.BytesIO(source) if isinstance(source, bytes) else source)


def frame_count(source):
    """How many frames (of an animated GIF, APNG or WebP) or pages (of a TIFF) ``source`` (a
    path, or the bytes of a file) holds; 1 for a file Pillow cannot read (reading it says
    why)."""
    try:
        with _open(source) as image:
            return max(1, int(getattr(image, "n_frames", 1)))
    except (OSError, SyntaxError, ValueError, UnidentifiedImageError,
            Image.DecompressionBombError):
        return 1


def _16_bit_to_8(samples, how, where):
    if how is None:
        raise ImageError(f"{where}: 16-bit gray images have more than 8 bits per pixel; say how "
                         "to make them 8-bit with {from_16_bit} high-byte or {from_16_bit} "
                         "scale (no silent rescaling)", mentions=("from_16_bit",))
    if how == "high-byte":
        return (samples >> 8).astype(np.uint8), "took the high byte of its 16-bit samples"
    low, high = int(samples.min()), int(samples.max())
    if high == low:
        return np.zeros(samples.shape, np.uint8), "scaled its 16-bit samples (all equal) to 0"
    scaled = np.rint((samples - low) * (255.0 / (high - low))).astype(np.uint8)
    return scaled, f"scaled its 16-bit samples {low}..{high} to 0..255"


def _pixel_limit():
    """The pixels a picture may have at most (Pillow's decompression-bomb limit, twice
    ``PIL.Image.MAX_IMAGE_PIXELS``: 178,956,970 unless changed); a larger one is refused.
    Pillow warns of one past ``MAX_IMAGE_PIXELS`` and reads it; the command line, quietly."""
    return 2 * Image.MAX_IMAGE_PIXELS


def read_image(source, *, name=None, frame=None, from_16_bit=None):
    """Read one frame of ``source`` (a path, or a file's bytes) as upright 8-bit gray.

    8-bit gray as is, colour or palette through ``Image.convert("L")`` (ITU-R 601-2 luma),
    after the EXIF orientation is applied; 16-bit gray only with ``from_16_bit`` (one of
    FROM_16_BIT), deeper samples never. ``frame`` picks a frame or page (default the first).
    Returns an :class:`InputImage` whose ``note`` says what was done; raises
    :class:`ImageError`.
    """
    if from_16_bit is not None and from_16_bit not in FROM_16_BIT:
        raise ParameterError("from_16_bit", f"must be one of {', '.join(FROM_16_BIT)} or None, "
                                            f"not {from_16_bit!r}")
    where = name if name is not None else str(source)
    notes = []
    try:
        with _open(source if isinstance(source, bytes) else Path(source)) as image:
            if frame:
                try:
                    image.seek(frame)
                except EOFError:
                    raise ImageError(f"{where}: has no frame {frame}") from None
            deep = _deep_colour(image)  # before load(), which discards the tiles
            image.load()
            orientation = image.getexif().get(0x0112, 1)
            upright = image
            if orientation in range(2, 9):
                upright = ImageOps.exif_transpose(image)
                notes.append(f"turned upright by its EXIF orientation ({orientation})")
            mode = upright.mode
            if mode in _DEEPER_MODES:
                raise ImageError(f"{where}: {mode} images have more than 16 bits per pixel; "
                                 "convert to 8-bit gray first (no silent rescaling)")
            if mode in _16_BIT_MODES or mode == "I":
                samples = np.asarray(upright).astype(np.int64)
                if samples.size and (samples.min() < 0 or samples.max() > 65535):
                    raise ImageError(f"{where}: {mode} samples beyond 16 bits; convert to "
                                     "8-bit gray first (no silent rescaling)")
                pixels, note = _16_bit_to_8(samples, from_16_bit, where)
                notes.append(note)
            elif deep:
                if from_16_bit != "high-byte":
                    raise ImageError(
                        f"{where}: {deep} images have more than 8 bits per pixel; Pillow reads "
                        "only their high bytes, so {from_16_bit} high-byte is the one way to "
                        "take them" + ("" if from_16_bit else " (no silent rescaling)"),
                        mentions=("from_16_bit",))
                pixels = np.asarray(upright.convert("L"), dtype=np.uint8)
                notes.append(f"took the high byte of its {deep} samples, converted to 8-bit "
                             "gray (ITU-R 601-2 luma)")
            else:
                if mode != "L":
                    notes.append(f"converted {mode} to 8-bit gray (ITU-R 601-2 luma)")
                pixels = np.asarray(upright if mode == "L" else upright.convert("L"),
                                    dtype=np.uint8)
    except FileNotFoundError:
        raise ImageError(f"{where}: no such file") from None
    except IsADirectoryError:
        raise ImageError(f"{where}: is a directory, not an image") from None
    except UnidentifiedImageError:
        raise ImageError(f"{where}: not an image Pillow can read") from None
    except Image.DecompressionBombError:
        raise ImageError(f"{where}: too large: more than {_pixel_limit()} pixels, Pillow's "
                         "decompression-bomb limit") from None
    except ImageError:
        raise
    except (OSError, SyntaxError, ValueError) as error:  # truncated or corrupt data
        raise ImageError(f"{where}: cannot decode image ({error})") from None
    try:
        check_image(pixels, name=where)
    except (TypeError, ValueError) as error:
        raise ImageError(str(error)) from None
    return InputImage(where, pixels, "; ".join(notes))


def load_image(path, *, frame=None, from_16_bit=None):
    """A picture file as the 2-D ``uint8`` array the detectors take, by the command line's rules.

    Colour and palette pictures become gray with Pillow's ``convert("L")`` (ITU-R 601-2 luma),
    the EXIF orientation is applied, 16-bit gray is taken only with ``from_16_bit``
    (``"high-byte"`` or ``"scale"``, see FROM_16_BIT); ``frame`` picks a frame of an animated
    GIF, APNG or WebP, or a page of a TIFF (default the first).

    Raises
    ------
    ImageError
        (a ValueError) for a file that cannot be read, or not without losing information.

    Examples
    --------
    >>> import cornerpipe, skimage.data, PIL.Image, tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "camera.png")
    >>> PIL.Image.fromarray(skimage.data.camera()).save(path)
    >>> cornerpipe.load_image(path).shape
    (512, 512)
    """
    return read_image(path, frame=frame, from_16_bit=from_16_bit).pixels


def is_video(path):
    return Path(path).suffix.lower() in VIDEO_EXTENSIONS


def _av_error(path, error):
    return ImageError(f"{path}: not a video PyAV can read ({error})")


def video_frame_count(path):
    """The frames of ``path``'s first video stream: from its header, else by reading its
    packets (no decoding)."""
    need("video")
    import av
    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise ImageError(f"{path}: has no video stream")
            stream = container.streams.video[0]
            if stream.frames:
                return stream.frames
            return sum(1 for packet in container.demux(stream) if packet.size)
    except FileNotFoundError:
        raise ImageError(f"{path}: no such file") from None
    except av.FFmpegError as error:
        raise _av_error(path, error) from None


def video_frames(path, indices):
    """(index, (H, W) uint8 luma) for the frames of ``path`` whose index is in ``indices`` (a
    range), decoded one by one by PyAV."""
    need("video")
    import av
    try:
        with av.open(str(path)) as container:
            for index, frame in enumerate(container.decode(video=0)):
                if index >= indices.stop:
                    break
                if index in indices:
                    yield index, frame.to_ndarray(format="gray")
    except av.FFmpegError as error:
        raise _av_error(path, error) from None


def default_image():
    """scikit-image's 512 x 512 ``camera``, shipped in its wheel (no network needed)."""
    need("pictures")
    import skimage.data
    return InputImage(DEFAULT_IMAGE_NAME, skimage.data.camera())


def write_overlay(path, pixels, corners, radius=3):
    """Write the image in gray with each corner ringed in red, like Kraft 2008 figs. 3 and 4."""
    picture = Image.fromarray(pixels).convert("RGB")
    draw = ImageDraw.Draw(picture)
    for x, y in zip(corners.x.tolist(), corners.y.tolist()):
        draw.ellipse((x - radius, y - radius, x + radius, y + radius), outline=(255, 32, 32))
    picture.save(path)   # into an existing folder: the command line stages its overlays
