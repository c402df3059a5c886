"""Writing output files, the same way everywhere: parent folders made as needed, JSON with
one layout."""

import json
from pathlib import Path

__all__ = ["write_text", "json_text", "write_json"]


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
