"""Dataset cards: YAML files in ``data_manifests/`` that say how a dataset is made and what it holds.

A card::

    name: demo
    description: ...
    generator: {n_plants: 4, seed: 7, camera: mixed, profile: default}
    files: 33                 # files under the folder, recursive
    samples_sha256: 3f2a...   # sha256 of samples.csv

``build_dataset`` regenerates the folder with :func:`sunkit.synth.generate_dataset` and
``verify_dataset`` checks a folder against its card.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from sunkit.errors import DataFileError, ValidationError

__all__ = ["DatasetCard", "MANIFEST_DIR", "load_card", "verify_dataset", "build_dataset", "sha256_file"]

MANIFEST_DIR = Path(__file__).resolve().parents[1] / "data_manifests"
_KEYS = ("name", "description", "generator", "files", "samples_sha256")


@dataclass(frozen=True)
class DatasetCard:
    """A dataset card (see the module docstring)."""

    name: str
    description: str
    generator: dict = field(default_factory=dict)
    files: int | None = None
    samples_sha256: str | None = None
    source: str | None = None


def sha256_file(path: str | Path, *, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file, streamed."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def load_card(name_or_path: str | Path) -> DatasetCard:
    """Load a card by name (``demo`` -> ``data_manifests/demo.yaml``) or by path."""
    p = Path(name_or_path)
    if not p.suffix:
        p = MANIFEST_DIR / f"{name_or_path}.yaml"
    if not p.is_file():
        known = sorted(q.stem for q in MANIFEST_DIR.glob("*.yaml")) if MANIFEST_DIR.is_dir() else []
        raise DataFileError(f"{p}: dataset card not found (known cards: {', '.join(known) or 'none'})")
    try:
        raw = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ValidationError(f"{p}: not valid YAML ({e})") from None
    if not isinstance(raw, dict):
        raise ValidationError(f"{p}: a card must be a mapping with keys {', '.join(_KEYS)}")
    missing = [k for k in ("name", "description", "generator") if k not in raw]
    if missing:
        raise ValidationError(f"{p}: card is missing key(s) {', '.join(missing)}")
    if not isinstance(raw["generator"], dict) or "n_plants" not in raw["generator"] or "seed" not in raw["generator"]:
        raise ValidationError(f"{p}: 'generator' must be a mapping with at least n_plants and seed")
    return DatasetCard(
        name=str(raw["name"]),
        description=str(raw["description"]),
        generator=dict(raw["generator"]),
        files=None if raw.get("files") is None else int(raw["files"]),
        samples_sha256=None if raw.get("samples_sha256") is None else str(raw["samples_sha256"]),
        source=str(p),
    )


def _count_files(folder: Path) -> int:
    return sum(1 for q in folder.rglob("*") if q.is_file() and not q.name.startswith("."))


def verify_dataset(folder: str | Path, card: DatasetCard | str | Path) -> dict:
    """Check a dataset folder against its card.

    Returns
    -------
    dict
        ``{"files": int, "samples_sha256": str}`` as found.

    Raises
    ------
    ValidationError
        The file count or the checksum of ``samples.csv`` differs from the card (both named).
    """
    if not isinstance(card, DatasetCard):
        card = load_card(card)
    folder = Path(folder)
    samples = folder / "samples.csv"
    if not samples.is_file():
        raise DataFileError(f"{samples}: not found; is {folder} a dataset folder?")
    found = {"files": _count_files(folder), "samples_sha256": sha256_file(samples)}
    problems = []
    if card.files is not None and found["files"] != card.files:
        problems.append(f"{found['files']} files, card {card.name!r} expects {card.files}")
    if card.samples_sha256 and found["samples_sha256"] != card.samples_sha256:
        problems.append(
            f"samples.csv sha256 {found['samples_sha256'][:12]}..., card expects {card.samples_sha256[:12]}..."
        )
    if problems:
        raise ValidationError(f"{folder}: does not match card {card.source or card.name}: " + "; ".join(problems))
    return found


def build_dataset(card: DatasetCard | str | Path, out_dir: str | Path, *, progress: bool = True,
                  verify: bool = True) -> Path:
    """Regenerate a card's dataset into ``out_dir`` and (by default) verify it against the card."""
    from sunkit.synth import generate_dataset

    if not isinstance(card, DatasetCard):
        card = load_card(card)
    generate_dataset(out_dir, progress=progress, **card.generator)  # returns out_dir / "samples.csv"
    out = Path(out_dir)
    if verify:
        verify_dataset(out, card)
    return out
