"""The exceptions of isac.

Bad input (a parameter outside its range, an unknown key, a malformed report) raises a
subclass of both :class:`IsacError` and :class:`ValueError`, with the message the ``isac``
command prints (the parameter named); a parameter of the wrong type is an
:class:`InvalidTypeError`, which is also a ``TypeError``. Whatever is wrong inside a report
(a field's type or value, an AP that did not sense) is an :class:`InvalidReportError`, in
``EdgeServer.localize`` and ``Session.submit`` alike. Numerical outcomes and internal errors have their own
classes. A panic in the Rust code reaches Python as ``pyo3_runtime.PanicException``.
"""

from __future__ import annotations


class IsacError(Exception):
    """Base class of every error isac raises."""


class InvalidParameterError(IsacError, ValueError):
    """A parameter is outside its allowed range, or unknown (the message names it)."""


class InvalidTypeError(InvalidParameterError, TypeError):
    """A parameter of the wrong type (a bool where a count is meant, text where a number is);
    both an :class:`InvalidParameterError` and a ``TypeError``."""


class InvalidReportError(IsacError, ValueError):
    """A measurement report handed to the edge server is unusable."""


class IncompatibleError(IsacError, ValueError):
    """Results that cannot be merged (other configuration, seed, trials or shards)."""


class NumericalError(IsacError, ArithmeticError):
    """A computation impossible for these inputs: no feasible subset, a singular geometry."""


class InternalError(IsacError, RuntimeError):
    """Something failed inside isac (e.g. a file could not be written)."""


__all__ = [
    "IsacError",
    "InvalidParameterError",
    "InvalidTypeError",
    "InvalidReportError",
    "IncompatibleError",
    "NumericalError",
    "InternalError",
]
