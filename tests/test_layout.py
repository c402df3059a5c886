"""The package's layout is the one docs/architecture.md describes: its "where things are"
table names every top-level module and folder of src/cornerpipe, and imports only run the way
the table allows."""

import ast
import re
from pathlib import Path

import cornerpipe

PACKAGE = Path(cornerpipe.__file__).parent
ARCHITECTURE = PACKAGE.parents[1] / "docs" / "architecture.md"

#: What each room may import from the package (the table's last column).
ALLOWED = {
    "extras": set(), "spec": set(), "harris": set(), "orb": {"spec"}, "results": {"spec"},
    "model": {"spec", "harris", "orb", "results"}, "grid": {"spec", "results"},
    "cpu": {"spec", "harris", "orb", "results"},
    "detect": {"spec", "orb", "model", "grid", "cpu", "results"},
    "images": {"spec", "extras"}, "files": set(), "tools": set(), "batch": {"extras"},
    "inputs": {"spec", "images"},
    "quality": {"spec", "detect", "images", "files", "batch"},
    "tracking": {"spec", "extras", "detect", "cpu", "orb", "results", "gateware", "sim",
                 "boards"},
    "gateware": {"spec", "harris", "orb"},
    "sim": {"spec", "harris", "orb", "results", "gateware", "files", "tools"},
    "synth": {"spec", "gateware", "sim", "files", "tools", "images", "batch"},
    "ip": {"spec", "gateware", "files"},
    "boards": {"spec", "results", "gateware", "sim", "synth", "tools"},
    "formal": {"spec", "gateware", "tools"},
}
TOP = {"cli", "demo", "__main__", "__init__"}   # on top: they may import anything


def room(path):
    """The top-level module or folder a file of the package belongs to."""
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def imported_rooms(path):
    """The rooms ``path`` imports from, resolving relative imports."""
    module = path.relative_to(PACKAGE).with_suffix("").parts
    package = module[:-1] if path.name != "__init__.py" else module[:-1]
    rooms = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
            target = (*base, *(node.module.split(".") if node.module else ()))
            names = [target] if node.module else [(*base, alias.name) for alias in node.names]
            rooms |= {name[0] for name in names if name}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cornerpipe."):
            rooms.add(node.module.split(".")[1])
    return rooms


def test_imports_only_run_downwards():
    wrong = []
    for path in sorted(PACKAGE.rglob("*.py")):
        own = room(path)
        if own in TOP:
            continue
        for other in imported_rooms(path) - {own}:
            if other not in ALLOWED[own]:
                wrong.append(f"{path.relative_to(PACKAGE)} imports {other}")
    assert wrong == []


def test_the_table_names_every_room():
    text = ARCHITECTURE.read_text()
    table = text[text.index("## Where things are"):text.index("## Block diagram")]
    named = set()
    for line in table.splitlines():
        if line.startswith("| `"):
            first = line.split("|")[1]
            named |= {name.rstrip("/").removesuffix(".py").split("/")[0]
                      for name in re.findall(r"`([^`]+)`", first)}
    rooms = {room(path) for path in PACKAGE.iterdir()
             if path.suffix == ".py" or (path.is_dir() and (path / "__init__.py").exists())}
    assert named == rooms
    # Every room the import rule speaks of is one of the table's.
    assert set(ALLOWED) | TOP - {"__init__"} <= rooms
