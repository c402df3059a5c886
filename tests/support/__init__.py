"""What the tests share: the command line run in this process or in a process of its own, the
prefix of its one-line errors, and pictures saved as files."""

import os
import subprocess
import sys
from pathlib import Path

from PIL import Image

import cornerpipe
from cornerpipe.cli import main

__all__ = ["ERROR", "SOURCE", "only_error", "process", "run", "run_process", "save"]

#: How every one-line error of the command line starts.
ERROR = "cornerpipe: error: "
#: The src folder these tests import cornerpipe from.
SOURCE = Path(cornerpipe.__file__).parents[1]


def run(capsys, *argv):
    """``cornerpipe ARGV`` in this process: (exit status, standard output, stderr's lines)."""
    status = main([*map(str, argv)])
    captured = capsys.readouterr()
    return status, captured.out, captured.err.splitlines()


def only_error(err):
    """The message of ``err`` (stderr's lines), which must be one error line, no traceback."""
    [line] = err
    assert line.startswith(ERROR) and "Traceback" not in line, line
    return line[len(ERROR):]


def save(path, pixels, mode=None, **options):
    """``pixels`` saved as the picture ``path`` (converted to ``mode`` first if given)."""
    picture = Image.fromarray(pixels)
    if mode is not None:
        picture = picture.convert(mode)
    picture.save(path, **options)
    return path


def _environment(extra=None):
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(SOURCE), path])),
            **(extra or {})}


def process(*argv, env=None, text=True, **options):
    """``python -m cornerpipe ARGV`` with these tests' cornerpipe, started (a Popen with
    stdout and stderr piped)."""
    return subprocess.Popen([sys.executable, "-m", "cornerpipe", *map(str, argv)],
                            env=_environment(env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=text, **options)


def run_process(*argv, env=None, **options):
    """``python -m cornerpipe ARGV`` with these tests' cornerpipe, run to its end (a
    CompletedProcess with the output as text)."""
    return subprocess.run([sys.executable, "-m", "cornerpipe", *map(str, argv)],
                          env=_environment(env), capture_output=True, text=True, **options)
