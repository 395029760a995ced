"""The ``sunkit`` command (stable interface: ``data_manifests/CONTRACT.md``).

One module per group of commands registers them on :data:`sunkit.cli.app.app`:
:mod:`~sunkit.cli.data` (``synth``, ``synth-crops``, ``dataset``, ``demo``),
:mod:`~sunkit.cli.importer` (``import coco``, ``import realsense``, ``import intrinsics``),
:mod:`~sunkit.cli.segment` (``segment``, ``model-info``), :mod:`~sunkit.cli.refine` (``refine``),
:mod:`~sunkit.cli.measure` (``measure``, ``evaluate``) and :mod:`~sunkit.cli.train` (``train``,
``ablation``).
"""

from __future__ import annotations

from sunkit.cli import data, importer, measure, refine, segment, train  # noqa: F401  (each registers its commands)
from sunkit.cli.app import app

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point."""
    app(prog_name="sunkit")
