"""The sunkit error family.

Every error raised at a public boundary is a :class:`SunkitError`, so a caller (the CLI, the batch
runner, a notebook) can catch the project's errors without catching programming mistakes. Messages
name the file, the row or the field, and say what was expected and what was found.
"""

from __future__ import annotations

__all__ = [
    "SunkitError",
    "DataFileError",
    "ValidationError",
    "ManifestError",
    "CaptureError",
    "IntrinsicsError",
    "LabelError",
    "MeasurementError",
    "ModelError",
]


class SunkitError(Exception):
    """Base class of every error sunkit raises on purpose."""


class DataFileError(SunkitError, OSError):
    """A file is missing, unreadable or truncated."""


class ValidationError(SunkitError, ValueError):
    """A field has the wrong type, shape, range or value."""


class ManifestError(ValidationError):
    """A manifest (samples.csv, measurements.csv) is unusable as a whole or in one row."""


class CaptureError(ValidationError):
    """A capture's colour or depth image does not satisfy the data contract."""


class IntrinsicsError(ValidationError):
    """An intrinsics JSON is missing a key or holds an impossible value."""


class LabelError(ValidationError):
    """A YOLO-seg label file has a malformed line."""


class MeasurementError(SunkitError, ValueError):
    """The geometry cannot give a trustworthy number (too few points, empty mask, ...)."""


class ModelError(SunkitError, RuntimeError):
    """The segmentation model cannot be built, loaded or trained as asked."""
