"""numba's disk cache of the kernels, keyed on every source their machine code comes from.

numba keys a cached function on its own file's contents. The kernels here compile in code and
constants of other modules (:mod:`.intrinsics`, :mod:`cornerpipe.spec`, ...), so an edit of one
of those alone, or an upgrade of cornerpipe that changes only them (pip leaves numba's files in
``__pycache__``), would load machine code compiled from the old ones. :func:`key_on_sources`
puts the digest of :data:`SOURCES` beside numba's own key for the functions of this package;
it must run before they are defined: importing this module runs it, and :mod:`cornerpipe.cpu`
imports it first.

It extends numba's cache locators (``numba.core.caching``), which numba does not document:
where they are not as expected, the kernels are cached as numba keys them.
"""

import functools
import hashlib
from pathlib import Path

__all__ = ["SOURCES", "KEYED", "sources_digest", "key_on_sources"]

_PACKAGE = Path(__file__).resolve().parent

#: The files the kernels compile from: this package's, and the modules of cornerpipe they import
#: (tests/cpu checks that none is missing).
SOURCES = (*sorted(_PACKAGE.glob("*.py")),
           *(_PACKAGE.parent / name for name in ("spec.py", "orb.py", "harris.py")))


@functools.cache
def sources_digest():
    """The SHA-256 of :data:`SOURCES`' contents, once per process (a file that cannot be read,
    as in a frozen application, counts as empty: numba's own key still covers the kernel)."""
    digest = hashlib.sha256()
    for path in SOURCES:
        try:
            contents = path.read_bytes()
        except OSError:
            contents = b""
        digest.update(path.name.encode() + b"\0" + contents)
    return digest.hexdigest()


def _keyed(locator_class):
    """``locator_class`` (one of numba's) for this package's functions only, with
    :func:`sources_digest` in their key."""

    class Keyed(locator_class):
        @classmethod
        def from_function(cls, py_func, py_file):
            if Path(py_file).resolve().parent != _PACKAGE:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return super().get_source_stamp(), sources_digest()

    Keyed.__name__ = Keyed.__qualname__ = f"SourcesKeyed{locator_class.__name__}"
    return Keyed


@functools.cache
def key_on_sources():
    """Put the keyed locators ahead of numba's own, once; True where numba's cache is laid
    out as expected."""
    from numba.core import caching
    implementation = getattr(caching, "CacheImpl", getattr(caching, "_CacheImpl", None))
    locators = getattr(implementation, "_locator_classes", None)
    base = getattr(caching, "_CacheLocator", None)
    if not isinstance(locators, list) or base is None or not all(
            isinstance(each, type) and issubclass(each, base) for each in locators):
        return False
    locators[:0] = [_keyed(each) for each in locators]
    return True


#: Whether the kernels' cache is keyed on :data:`SOURCES` in this process.
KEYED = key_on_sources()
