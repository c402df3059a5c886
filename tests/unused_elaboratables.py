"""Components built only to read an attribute or to see their constructor fail.

Amaranth warns (UnusedElaboratable) about every component that is never elaborated, when the
garbage collector gets to it, which may be in the middle of some later test. These helpers
collect such components on the spot, with that one warning ignored.
"""

import contextlib
import gc
import warnings

from amaranth.hdl import UnusedElaboratable

__all__ = ["never_elaborated", "construction_error", "attributes"]


@contextlib.contextmanager
def never_elaborated():
    """Ignore UnusedElaboratable for the components dropped inside, and collect them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnusedElaboratable)
        yield
        gc.collect()


def construction_error(build, **options):
    """(TypeError or ValueError, message) of what ``build(**options)`` raises."""
    with never_elaborated():
        try:
            build(**options)
        except (TypeError, ValueError) as error:
            # The builtin kind: a cornerpipe.spec.ParameterError is the ValueError it derives from.
            return (TypeError if isinstance(error, TypeError) else ValueError), str(error)
    raise AssertionError(f"{build.__name__}(**{options!r}) raised nothing")


def attributes(build, names, **options):
    """The attributes ``names`` of ``build(**options)``, built for nothing else."""
    with never_elaborated():
        component = build(**options)
        values = tuple(getattr(component, name) for name in names)
        del component
    return values
