"""Writing output files, the same way everywhere: parent folders made as needed, JSON with
one layout, ``-`` for standard output, and the writers that append one record at a time."""

import csv
import json
import sys
from pathlib import Path

__all__ = ["write_text", "json_text", "write_json", "CsvWriter", "JsonLinesWriter",
           "JsonListWriter"]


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


class _Appender:
    """A file (``-``: standard output) that is written record by record and flushed after each,
    so that whatever ends the run later, every record written so far is in it, whole."""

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

    def add(self, record):
        self.write(record)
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


class CsvWriter(_Appender):
    """CSV with a ``header`` row; a record is a list of rows."""

    def __init__(self, path, header):
        self._header = header
        super().__init__(path, newline="")

    def start(self):
        self._writer = csv.writer(self._file)
        self._writer.writerow(self._header)

    def write(self, rows):
        self._writer.writerows(rows)


class JsonLinesWriter(_Appender):
    """JSON Lines: one JSON object per line."""

    def write(self, record):
        self._file.write(json.dumps(record, separators=(",", ":")) + "\n")


class JsonListWriter(_Appender):
    """One JSON object, ``{**head, key: [record, ...]}``, written as the records come: one
    record per line inside the list, the closing brackets on :meth:`close`."""

    def __init__(self, path, head, key):
        self._head, self._key, self._count = head, key, 0
        super().__init__(path)

    def start(self):
        opening = json.dumps({**self._head, self._key: []})
        self._file.write(opening[:-2])   # everything but the list's closing "]}"

    def write(self, record):
        self._file.write(("," if self._count else "") + "\n"
                         + json.dumps(record, separators=(",", ":")))
        self._count += 1

    def end(self):
        self._file.write("\n]}\n")
