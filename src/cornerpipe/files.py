"""Writing output files, the same way everywhere: parent folders made as needed, JSON with
one layout, ``-`` for standard output, and the writers that append one record at a time."""

import csv
import io
import json
import sys
from pathlib import Path

__all__ = ["write_text", "json_text", "write_json", "csv_text", "json_line", "CsvWriter",
           "JsonLinesWriter", "JsonListWriter", "NpzWriter"]


def write_text(path, text):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def json_text(document):
    """``document`` as the JSON text cornerpipe writes: indented by one, a newline at the end."""
    return json.dumps(document, indent=1) + "\n"


def write_json(path, document):
    return write_text(path, json_text(document))


def csv_text(rows):
    """``rows`` as CSV text, the way :class:`CsvWriter` writes them."""
    text = io.StringIO()
    csv.writer(text).writerows(rows)
    return text.getvalue()


def json_line(record):
    """``record`` as compact JSON on one line, without the newline: a record of
    :class:`JsonLinesWriter` and :class:`JsonListWriter`."""
    return json.dumps(record, separators=(",", ":"))


class _Appender:
    """A file (``-``: standard output) that is written record by record and flushed after each,
    so that whatever ends the run later, every record written so far is in it, whole.

    A record comes as its text (:func:`csv_text`, :func:`json_line`), which the caller can make
    where the work is done, in parallel."""

    def __init__(self, path, newline=None):
        if str(path) == "-":
            self._file, self._own = sys.stdout, False
        else:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            self._file = open(path, "w", newline=newline)  # noqa: SIM115 (closed in close)
            self._own = True
        self.start()
        self._file.flush()

    def start(self):
        """Write what comes before the first record."""

    def end(self):
        """Write what comes after the last record."""

    def add(self, text):
        self.write(text)
        self._file.flush()

    def close(self):
        try:
            self.end()
            self._file.flush()
        finally:
            if self._own:
                self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()


#: A long record goes out in pieces of this many characters, each flushed: a reader that
#: goes away (``| head``) is noticed at the next piece, not only at the next record.
PIECE = 1 << 16


class CsvWriter(_Appender):
    """CSV with a ``header`` row; a record is the text of some rows (:func:`csv_text`)."""

    def __init__(self, path, header):
        self._header = header
        super().__init__(path, newline="")

    def start(self):
        self._file.write(csv_text([self._header]))

    def write(self, text):
        for start in range(0, len(text), PIECE):
            self._file.write(text[start:start + PIECE])
            self._file.flush()


class JsonLinesWriter(_Appender):
    """JSON Lines: one JSON object (:func:`json_line`) per line."""

    def write(self, text):
        self._file.write(text + "\n")


class JsonListWriter(_Appender):
    """One JSON object, ``{**head, key: [record, ...]}``, written as the records come: one
    record per line inside the list, the closing brackets on :meth:`close`."""

    def __init__(self, path, head, key):
        self._head, self._key, self._count = head, key, 0
        super().__init__(path)

    def start(self):
        opening = json.dumps({**self._head, self._key: []})
        self._file.write(opening[:-2])   # everything but the list's closing "]}"

    def write(self, text):
        self._file.write(("," if self._count else "") + "\n" + text)
        self._count += 1

    def end(self):
        self._file.write("\n]}\n")


class NpzWriter:
    """Every image's corners as arrays in one ``.npz`` (``-``: standard output), written when
    closed: ``images`` (the names, in order), ``image`` (each corner's index into them), ``x``,
    ``y``, ``score``, and ``harris``, ``angle`` and ``descriptors`` ((N, 32) uint8) when every
    image's corners have them.

    A record comes as (name, Corners)."""

    def __init__(self, path):
        self._path, self._names, self._parts = path, [], []
        if str(path) != "-":
            Path(path).parent.mkdir(parents=True, exist_ok=True)

    def add(self, record):
        name, corners = record
        self._names.append(name)
        self._parts.append(corners)

    def close(self):
        import numpy as np

        parts = self._parts
        arrays = {"images": np.array(self._names, dtype=str),
                  "image": np.repeat(np.arange(len(parts), dtype=np.int32),
                                     [len(part) for part in parts])}
        given = [name for name in ("harris", "angle", "descriptors")
                 if parts and all(getattr(part, name) is not None for part in parts)]
        for name in ["x", "y", "score", *given]:
            arrays[name] = (np.concatenate([getattr(part, name) for part in parts]) if parts
                            else np.zeros(0, dtype=np.int32))
        if str(self._path) == "-":
            np.savez(sys.stdout.buffer, **arrays)
        else:
            with open(self._path, "wb") as file:   # np.savez would add .npz to another name
                np.savez(file, **arrays)
