"""Typed errors of tissuesim, all rooted in :class:`TissueSimError`.

The CLI turns any :class:`TissueSimError` into one line on stderr and exit
code 2; anything else is a bug and keeps its traceback.
"""

import math


class TissueSimError(Exception):
    """Root of every error tissuesim raises on purpose."""


class ParameterError(TissueSimError, ValueError):
    """A model parameter is missing, unknown, non-finite or out of range."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"parameter {field!r}: {message}")


def require_finite(field: str, value: float, strict: bool = True) -> None:
    """Raise :class:`ParameterError` for ``field`` unless ``value`` is finite and > 0
    (``strict``) or >= 0."""
    if not (math.isfinite(value) and (value > 0 if strict else value >= 0)):
        bound = "> 0" if strict else ">= 0"
        raise ParameterError(field, f"must be finite and {bound}, got {value}")


class UnitError(TissueSimError, ValueError):
    """A quantity on the command line lacks a unit or has the wrong one."""


class ProtocolError(TissueSimError, ValueError):
    """An indentation history is malformed (non-monotonic time, NaN, bad depth...)."""


class ModelValidityError(TissueSimError, ArithmeticError):
    """The deformation drove the model outside its validity (exponentials overflow)."""


class LibraryError(TissueSimError, LookupError):
    """A tissue-library entry is unknown, malformed or marked unusable."""


class DataFileError(TissueSimError, ValueError):
    """A data file (measured curve, history) cannot be read."""


class TissueMapError(DataFileError):
    """A tissue map (file or object) is malformed or does not fit its tissues."""


class OptionError(TissueSimError, ValueError):
    """Command-line options that contradict each other or have no effect."""


class OutputError(DataFileError):
    """An output cannot be written: refused before the run (folder, special file, name),
    or a write failed (no space left, ``/dev/full``)."""


class ValidityError(TissueSimError, ValueError):
    """A job outside the range its tissue was measured over, beyond the tissue itself,
    or too large to record (sample count, output size)."""


class KinematicsError(TissueSimError, ValueError):
    """A joint vector is outside its limits or of the wrong size."""


class UnreachableError(KinematicsError):
    """Inverse kinematics cannot reach a target within the joint limits."""


class SceneError(TissueSimError, ValueError):
    """A scene cannot be built as asked (unknown arm or indenter, bad size or placement)."""


class SimulationError(TissueSimError, RuntimeError):
    """A MuJoCo simulation diverged or raised a warning."""
