"""Writing output files, the same way everywhere: each file replaced whole (written beside
its target, then moved into place, so that a reader or a failed run never meets half a file),
JSON with one layout, ``-`` for standard output, and the writers that append one record at a
time."""

import contextlib
import csv
import io
import json
import os
import secrets
import shutil
import stat
import sys
import tempfile
from pathlib import Path

__all__ = ["write_text", "json_text", "write_json", "csv_text", "json_line", "place",
           "Staging", "staged_for", "CsvWriter", "JsonLinesWriter", "JsonListWriter",
           "NpzWriter"]


def _beside(target):
    """A new empty file, hidden, in ``target``'s folder (the same file system, so that it can
    be moved onto ``target``), and its descriptor open for writing; created with the mode of
    any new file (the umask applies), not mkstemp's 0600."""
    while True:
        path = target.with_name(f".{target.name}.{secrets.token_hex(4)}.part")
        try:
            return path, os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue


def place(written, target):
    """Move the file ``written`` onto ``target`` in one step, keeping the mode of the file
    it replaces."""
    with contextlib.suppress(FileNotFoundError):
        os.chmod(written, stat.S_IMODE(os.stat(target).st_mode))
    os.replace(written, target)


def _target(path):
    """Where writing ``path`` goes: the file a symbolic link names, not the link."""
    return Path(os.path.realpath(path))


def write_text(path, text):
    """Write ``text`` to ``path`` (its folders made as needed), replacing the file whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    target = _target(path)
    written, descriptor = _beside(target)
    try:
        with open(descriptor, "w") as file:
            file.write(text)
        place(written, target)
    except BaseException:
        written.unlink(missing_ok=True)
        raise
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

    A file goes to a hidden file beside ``path`` (whose folder must exist), which
    :meth:`close` moves onto ``path`` (``keep``) or deletes, leaving whatever ``path`` held;
    standard output streams. A record comes as its text (:func:`csv_text`, :func:`json_line`),
    which the caller can make where the work is done, in parallel."""

    def __init__(self, path, newline=None):
        self._written, self._closed = None, False
        if str(path) == "-":
            self._file = sys.stdout
        else:
            self._target = _target(path)
            self._written, descriptor = _beside(self._target)
            self._file = open(descriptor, "w", newline=newline)  # noqa: SIM115 (in close)
        self.start()
        self._file.flush()

    def start(self):
        """Write what comes before the first record."""

    def end(self):
        """Write what comes after the last record."""

    def add(self, text):
        self.write(text)
        self._file.flush()

    def close(self, keep=True):
        """End the file; with ``keep`` false, a file is deleted instead of put in place. Once
        closed, closing again does nothing."""
        if self._closed:
            return
        self._closed = True
        if self._written is None:
            self.end()
            self._file.flush()
            return
        try:
            if keep:
                self.end()
                self._file.close()
                place(self._written, self._target)
        finally:
            self._file.close()
            self._written.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc_info):
        self.close(keep=exc_type is None)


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
    image's corners have them. Like the other writers' files, it is written beside ``path``
    and moved onto it on :meth:`close` (``keep``), or not written at all.

    A record comes as (name, Corners)."""

    def __init__(self, path):
        self._path, self._names, self._parts, self._closed = path, [], [], False

    def add(self, record):
        name, corners = record
        self._names.append(name)
        self._parts.append(corners)

    def close(self, keep=True):
        """Write the arrays (``keep``) or nothing; once closed, closing again does nothing."""
        import numpy as np

        if self._closed:
            return
        self._closed = True
        if not keep:
            return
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
            return
        target = _target(self._path)
        written, descriptor = _beside(target)
        try:
            with open(descriptor, "wb") as file:   # np.savez would add .npz to another name
                np.savez(file, **arrays)
            place(written, target)
        finally:
            written.unlink(missing_ok=True)


class Staging:
    """A hidden folder beside some outputs, where the work writes each one before it is
    moved into place (:meth:`place`), one by one; :meth:`remove` deletes what is left.

    The folder is renamed before it is deleted: a file that work left running still writes
    goes with it, and one it starts later cannot be made (its folder is gone)."""

    def __init__(self, folder):
        self.folder = Path(tempfile.mkdtemp(prefix=".cornerpipe-", dir=folder))
        # mkdtemp's 0700 would keep out a cluster's workers that may write in ``folder``.
        os.chmod(self.folder, stat.S_IMODE(os.stat(folder).st_mode))

    def path(self, target):
        """Where the work writes ``target`` (:func:`staged_for` gives ``target`` back)."""
        return self.folder / Path(target).name

    def place(self, target):
        """Move the file written for ``target`` onto it, if there is one."""
        written = self.path(target)
        if written.exists():
            place(written, target)

    def remove(self):
        gone = self.folder.with_name(self.folder.name + ".gone")
        os.replace(self.folder, gone)
        shutil.rmtree(gone, ignore_errors=True)


def staged_for(written):
    """The output that ``written``, a path of a :class:`Staging` folder, is for."""
    written = Path(written)
    return written.parent.parent / written.name
