"""What ``cornerpipe track`` draws: an overlay video with the tracks of the last frames, and a
plot of inliers and time per frame."""

from collections import deque
from pathlib import Path

import numpy as np

__all__ = ["OverlayVideo", "plot_records", "TRAIL"]

#: The frames a drawn track reaches back.
TRAIL = 10


class OverlayVideo:
    """Frames written to a video (PyAV), each with its features' tracks over the last
    :data:`TRAIL` frames: a track follows a feature through the inlier matches of one frame
    to the next."""

    def __init__(self, path, fps=30):
        self.path, self.fps = Path(path), fps
        self.container = self.stream = None
        self.tracks = {}                 # feature index in the last frame -> its points
        self.lines = deque(maxlen=TRAIL)

    def add(self, pixels, features, inlier_pairs):
        from PIL import Image, ImageDraw
        tracks = {}
        for previous, current in inlier_pairs.tolist():
            trail = self.tracks.get(previous, [])[-(TRAIL - 1):]
            tracks[current] = trail + [tuple(features.points[current].tolist())]
        self.tracks = tracks
        picture = Image.fromarray(np.asarray(pixels)).convert("RGB")
        draw = ImageDraw.Draw(picture)
        for trail in tracks.values():
            if len(trail) > 1:
                draw.line(trail, fill=(0, 255, 0), width=1)
        for x, y in features.points.tolist():
            draw.ellipse((x - 1.5, y - 1.5, x + 1.5, y + 1.5), outline=(255, 0, 0))
        self._write(picture)

    def _write(self, picture):
        import av
        if self.container is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.container = av.open(str(self.path), "w")
            self.stream = self.container.add_stream("mpeg4", rate=self.fps)
            self.stream.width, self.stream.height = picture.size[0] // 2 * 2, \
                picture.size[1] // 2 * 2
            self.stream.pix_fmt = "yuv420p"
            self.stream.bit_rate = 4_000_000
        frame = av.VideoFrame.from_image(picture.crop((0, 0, self.stream.width,
                                                       self.stream.height)))
        for packet in self.stream.encode(frame):
            self.container.mux(packet)

    def close(self):
        if self.container is not None:
            for packet in self.stream.encode():
                self.container.mux(packet)
            self.container.close()
            self.container = None


def plot_records(records, path, labels=("cornerpipe",)):
    """Inliers (to the previous frame) and the time per frame of one or more runs of
    records (a list of lists, one per label) into the PNG ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import pyplot
    figure, (inliers, seconds) = pyplot.subplots(2, 1, figsize=(8, 5), sharex=True)
    for label, run in zip(labels, records):
        frames = [record["frame"] for record in run]
        inliers.plot(frames, [record["inliers"] for record in run], label=label)
        seconds.plot(frames, [1e3 * sum(record["seconds"].values()) for record in run],
                     label=label)
    inliers.set_ylabel("inliers")
    seconds.set_ylabel("ms per frame")
    seconds.set_xlabel("frame")
    inliers.legend(fontsize=8)
    for axis in (inliers, seconds):
        axis.grid(alpha=0.3)
    figure.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    pyplot.close(figure)
