"""The frame contract in the gateware's terms: the least and largest frames the processor
takes, and where a pixel sits in the stream of beats of ``lanes`` pixels. Every stage, the
processor, the IP core and the board engine read the frame's geometry from here."""

from ..spec import RADIUS

__all__ = ["MIN_SIZE", "GRID_MIN_CELL_WIDTH", "beats_behind", "height_fits", "min_width",
           "pixel_age", "width_fits"]

MIN_SIZE = 2 * RADIUS + 1


def beats_behind(pixels, lanes):
    """The beats a window reaching ``pixels`` to the right must wait for."""
    return -(-pixels // lanes)


def min_width(lanes):
    """The narrowest frame: 7 pixels, and at least three beats per line (the line buffers
    write a column back up to two cycles after reading it, and must not meet the read of the
    same address on the next line; see LineBuffers)."""
    return max(MIN_SIZE, 3 * lanes)


def width_fits(width, *, lanes, max_width):
    """Whether the frame width ``width`` (an Amaranth value) is one the processor takes: the
    gateware's reading of :meth:`~..processor.ProcessorConfig.check_frame`."""
    lane_bits = (lanes - 1).bit_length()
    return (width >= min_width(lanes)) & (width <= max_width) & (width[:lane_bits] == 0)


def height_fits(height, *, max_height):
    """Whether the frame height ``height`` (an Amaranth value) is one the processor takes."""
    return (height >= MIN_SIZE) & (height <= max_height)


def pixel_age(lanes, lag_beats, lane, dx):
    """How many pixels the pixel ``dx`` right of lane ``lane``'s centre is behind the newest
    pixel of the beat (its last lane), when the centres are ``lag_beats`` beats behind."""
    return lag_beats * lanes + (lanes - 1 - lane) - dx


#: The narrowest cells the grid on the keypoint list takes, in pixels: its memory keeps a word
#: per cell column of the widest frame (ORB-SLAM's cells are about 30 pixels).
GRID_MIN_CELL_WIDTH = 8
