"""Dataset cards and dataset folders: how a dataset is made, what it holds, and getting one on disk.

A card is a YAML file in ``data_manifests/`` (the folder layout is in ``data_manifests/CONTRACT.md``)::

    name: demo
    description: ...
    generator: {n_plants: 4, seed: 7, camera: mixed, profile: default}
    files: 33                 # files under the folder, recursive
    samples_sha256: 3f2a...   # sha256 of samples.csv

``build_dataset`` regenerates the folder with :func:`sunkit.synth.generate_dataset`,
``verify_dataset`` checks a folder against its card, and ``ensure_dataset`` does what a notebook's
"get the data" step needs: it reuses a folder that matches its card or generator parameters, builds
it when missing or stale, and returns the paths of its files. ``dataset_folder`` names a folder by
what it holds (``data/demo``, ``data/synth_n3_seed0_scale0.5``), so that other parameters get
another folder; ``open_dataset`` takes a folder of your own captures as it is, and
``describe_dataset`` says in one line what a dataset holds (labels, reference, truth).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import logging
import os
import re
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from sunkit.errors import DataFileError, ValidationError
from sunkit.io import read_samples

# sunkit.synth loads open3d, whose import inside a Jupyter kernel turns on its WebRTC visualiser and
# prints a banner into the cell (sunkit draws with plotly and pyvista, never with that visualiser);
# an explicit setting of the variable is kept
os.environ.setdefault("OPEN3D_DISABLE_WEB_VISUALIZER", "true")
from sunkit.synth import generate_dataset  # noqa: E402 - after the open3d setting above

__all__ = ["DatasetCard", "DatasetPaths", "MANIFEST_DIR", "load_card", "verify_dataset", "build_dataset",
           "ensure_dataset", "dataset_folder", "open_dataset", "describe_dataset", "sha256_file"]

log = logging.getLogger(__name__)

MANIFEST_DIR = Path(__file__).resolve().parents[1] / "data_manifests"
_KEYS = ("name", "description", "generator", "files", "samples_sha256")


@dataclass(frozen=True)
class DatasetCard:
    """A dataset card: how a dataset is made and what the result must be.

    Attributes
    ----------
    name : str
        The card's name (``demo``).
    description : str
        One paragraph on what the dataset holds.
    generator : dict
        Keyword arguments of :func:`sunkit.synth.generate_dataset` (at least ``n_plants`` and ``seed``).
    files : int or None
        Files under the dataset folder, recursive, hidden files excluded; None: not checked.
    samples_sha256 : str or None
        Hex sha256 of ``samples.csv``; None: not checked.
    source : str or None
        The YAML file the card was read from.
    """

    name: str
    description: str
    generator: dict = field(default_factory=dict)
    files: int | None = None
    samples_sha256: str | None = None
    source: str | None = None


def sha256_file(path: str | Path, *, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file, read in chunks.

    Parameters
    ----------
    path : str or Path
        The file.
    chunk : int, keyword-only
        Read size in bytes.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def load_card(name_or_path: str | Path) -> DatasetCard:
    """Load a card by name (``demo`` -> ``data_manifests/demo.yaml``) or by path.

    Parameters
    ----------
    name_or_path : str or Path
        A name without suffix (looked up in ``data_manifests/``) or the path of a YAML file.

    Returns
    -------
    DatasetCard

    Raises
    ------
    DataFileError
        No such card (the known names are listed).
    ValidationError
        Not valid YAML, or a required key (``name``, ``description``, ``generator`` with
        ``n_plants`` and ``seed``) is missing.
    """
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

    Parameters
    ----------
    folder : str or Path
        The dataset folder (holds ``samples.csv``).
    card : DatasetCard, str or Path
        The card, or its name or path (see :func:`load_card`).

    Returns
    -------
    dict
        ``{"files": int, "samples_sha256": str}`` as found.

    Raises
    ------
    ValidationError
        The file count or the checksum of ``samples.csv`` differs from the card (both named; with
        the checksum alone, the message says that the generator's bytes can differ between
        processors).
    DataFileError
        ``folder`` has no ``samples.csv``.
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
        hint = ""
        if len(problems) == 1 and card.samples_sha256 and found["samples_sha256"] != card.samples_sha256:
            hint = ("; the file count matches: a folder the card's generator built on another kind of processor "
                    "can differ by a few pixels (data_manifests/README.md, 'What a card holds')")
        raise ValidationError(f"{folder}: does not match card {card.source or card.name}: " + "; ".join(problems)
                              + hint)
    return found


def build_dataset(card: DatasetCard | str | Path, out_dir: str | Path, *, progress: bool = True,
                  verify: bool = True) -> Path:
    """Regenerate a card's dataset into ``out_dir`` and (by default) verify it against the card.

    Parameters
    ----------
    card : DatasetCard, str or Path
        The card, or its name or path (see :func:`load_card`).
    out_dir : str or Path
        Output folder (created; files of the same names are overwritten).
    progress : bool, keyword-only
        Show a progress bar.
    verify : bool, keyword-only
        Check the result with :func:`verify_dataset`.

    Returns
    -------
    Path
        ``out_dir``.

    Raises
    ------
    ValidationError
        ``verify`` and the result does not match the card.
    """
    if not isinstance(card, DatasetCard):
        card = load_card(card)
    generate_dataset(out_dir, progress=progress, **card.generator)  # returns out_dir / "samples.csv"
    out = Path(out_dir)
    if verify:
        verify_dataset(out, card)
    return out


# Getting a dataset on disk -------------------------------------------------------------------------

# the optional keyword arguments of generate_dataset that decide a dataset's bytes, with their
# defaults (progress and workers change how it is made, not what)
_GENERATOR_DEFAULTS = {k: p.default for k, p in inspect.signature(generate_dataset).parameters.items()
                       if p.default is not inspect.Parameter.empty and k not in ("progress", "workers")}
_GENERATOR_KEYS = ("n_plants", "seed", *_GENERATOR_DEFAULTS)
_GENERATED = ("samples.csv", "truth.csv", "measurements.csv", "synth_params.json")  # + captures/


@dataclass(frozen=True)
class DatasetPaths:
    """The files of a dataset folder (layout: ``data_manifests/CONTRACT.md``).

    Attributes
    ----------
    folder : Path
        The dataset folder.
    samples : Path
        ``samples.csv``, one row per capture.
    measurements : Path or None
        ``measurements.csv``, the manual (or simulated calliper) reference; None when absent.
    truth : Path or None
        ``truth.csv``, the exact generated diameter and thickness (mm) per plant; None when absent
        (real data has none).
    built : bool
        True when :func:`ensure_dataset` (re)generated the folder, False when it reused it.
    """

    folder: Path
    samples: Path
    measurements: Path | None
    truth: Path | None
    built: bool = False


def _generator(params: Mapping) -> dict:
    """Generator parameters with their defaults filled in, normalised for comparison."""
    unknown = sorted(set(params) - set(_GENERATOR_KEYS))
    if unknown:
        raise ValidationError(f"unknown generator parameter(s) {', '.join(unknown)}; expected "
                              + ", ".join(_GENERATOR_KEYS))
    missing = [k for k in ("n_plants", "seed") if k not in params]
    if missing:
        raise ValidationError(f"generator parameters need {' and '.join(missing)}")
    g = {**_GENERATOR_DEFAULTS, **params}
    g.update(n_plants=int(g["n_plants"]), seed=int(g["seed"]), image_scale=float(g["image_scale"]),
             first_plant=int(g["first_plant"]))
    return g


def _recorded_generator(folder: Path) -> dict | None:
    """The generator parameters recorded in ``synth_params.json``; None when the folder has none."""
    path = folder / "synth_params.json"
    if not path.is_file():
        return None
    try:
        recorded = json.loads(path.read_text())["generator"]
        return _generator({k: v for k, v in recorded.items() if k in _GENERATOR_KEYS})
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, ValidationError):
        return {}  # a damaged record: generated by sunkit, but matches nothing


def _stale_reason(folder: Path, card: DatasetCard, generator: dict) -> str | None:
    """Why the existing dataset in ``folder`` is not the one asked for (None: it is)."""
    if card.files is not None or card.samples_sha256:
        try:
            verify_dataset(folder, card)
        except ValidationError as e:
            return str(e)
        return None
    recorded = _recorded_generator(folder)
    if recorded is None or recorded == generator:
        return None
    changed = sorted(k for k in generator if recorded.get(k) != generator[k])
    made = ", ".join(f"{k}={recorded.get(k)!r}" for k in changed)
    asked = ", ".join(f"{k}={generator[k]!r}" for k in changed)
    return f"{folder}: made with {made}, asked for {asked}"


def _remove_generated(folder: Path) -> None:
    """Delete what :func:`sunkit.synth.generate_dataset` wrote into ``folder``; other files stay."""
    for name in _GENERATED:
        (folder / name).unlink(missing_ok=True)
    if (folder / "captures").is_dir():
        shutil.rmtree(folder / "captures")


def _paths(folder: Path, *, built: bool) -> DatasetPaths:
    def present(name: str) -> Path | None:
        return folder / name if (folder / name).is_file() else None

    return DatasetPaths(folder=folder, samples=folder / "samples.csv", measurements=present("measurements.csv"),
                        truth=present("truth.csv"), built=built)


def ensure_dataset(card_or_params: DatasetCard | str | Path | Mapping, out_dir: str | Path, *,
                   progress: bool = False, workers: int = 1) -> DatasetPaths:
    """Make sure ``out_dir`` holds the dataset asked for; build it when missing or stale.

    The "get the data" step of the notebooks, in one call. The dataset is either a card
    (``"demo"``, a card's path or a :class:`DatasetCard`) or a mapping of
    :func:`sunkit.synth.generate_dataset` parameters (``{"n_plants": 3, "seed": 0, "image_scale": 0.5}``).

    - ``out_dir/samples.csv`` missing: the dataset is generated (a card's is then verified against it).
    - Present: a card with a file count or checksum is verified with :func:`verify_dataset`; otherwise
      the generator parameters recorded in ``synth_params.json`` are compared with those asked for.
      A match is reused as it is.
    - Present but stale, and made by the generator (it has ``synth_params.json``): the generator's
      files (``samples.csv``, ``truth.csv``, ``measurements.csv``, ``synth_params.json``,
      ``captures/``) are deleted and the dataset is generated again; other files in the folder stay.
    - A folder without ``synth_params.json`` (real captures) is never changed: it is reused as it is
      for generator parameters (with a warning: they do not describe it), and a card it does not
      match raises. :func:`open_dataset` is the call for such a folder.

    Parameters
    ----------
    card_or_params : DatasetCard, str, Path or mapping
        A dataset card (name or path) or the generator parameters: ``n_plants`` and ``seed`` (required),
        ``camera``, ``profile``, ``split``, ``image_scale``, ``first_plant``.
    out_dir : str or Path
        The dataset folder (created when missing).
    progress : bool, keyword-only
        Show a progress bar while generating.
    workers : int, keyword-only
        Processes rendering plants in parallel while generating (the bytes do not depend on it).

    Returns
    -------
    DatasetPaths
        The folder and its ``samples.csv``, ``measurements.csv`` and ``truth.csv``.

    Raises
    ------
    ValidationError
        Unknown or missing generator parameters; a card's dataset that still does not match after
        generation; a folder of real captures that does not match the card asked for.
    DataFileError
        The card does not exist.
    """
    if isinstance(card_or_params, Mapping):
        card = DatasetCard(name="generated", description="generator parameters", generator=dict(card_or_params))
    else:
        card = card_or_params if isinstance(card_or_params, DatasetCard) else load_card(card_or_params)
    generator = _generator(card.generator)  # normalised, to compare with synth_params.json
    out = Path(out_dir)
    if (out / "samples.csv").is_file():
        reason = _stale_reason(out, card, generator)
        if reason is None:
            if not (out / "synth_params.json").is_file() and not (card.files is not None or card.samples_sha256):
                log.warning("%s holds no synth_params.json (captures not made by sunkit): used as it is, "
                            "whatever the generator parameters asked for", out)
            return _paths(out, built=False)
        if not (out / "synth_params.json").is_file():
            raise ValidationError(f"{reason}; {out} holds no synth_params.json (not generated by sunkit), "
                                  "so it is left as it is: delete it or choose another folder")
        log.warning("%s; regenerating it", reason)
        _remove_generated(out)
    # the parameters as given: synth_params.json records them verbatim
    generate_dataset(out, progress=progress, workers=workers, **card.generator)
    if card.files is not None or card.samples_sha256:
        verify_dataset(out, card)
    return _paths(out, built=True)


# Naming, opening and describing a dataset folder ----------------------------------------------------


def dataset_folder(root: str | Path, card_or_params: DatasetCard | str | Path | Mapping) -> Path:
    """The folder under ``root`` named after a dataset, so that another dataset gets another folder.

    A card gives its name (``root/demo``); generator parameters give ``synth_n<plants>_seed<seed>``
    followed by those that differ from :func:`sunkit.synth.generate_dataset`'s defaults
    (``root/synth_n3_seed0_scale0.5``, ``root/synth_n2_seed1_camera-d435``). Parameters that spell out
    a default name the same folder as those that leave it out.

    Parameters
    ----------
    root : str or Path
        The parent folder (not created).
    card_or_params : DatasetCard, str, Path or mapping
        As for :func:`ensure_dataset`.

    Returns
    -------
    Path
        ``root / name``.

    Raises
    ------
    ValidationError
        Unknown or missing generator parameters, or a card that does not load.
    DataFileError
        The card does not exist.
    """
    if not isinstance(card_or_params, Mapping):
        card = card_or_params if isinstance(card_or_params, DatasetCard) else load_card(card_or_params)
        return Path(root) / (re.sub(r"[^A-Za-z0-9._-]+", "_", card.name).strip("._") or "card")
    g = _generator(card_or_params)
    parts = [f"synth_n{g['n_plants']}", f"seed{g['seed']}"]
    for key, short in (("camera", "camera-"), ("profile", "profile-"), ("split", "split-"),
                       ("image_scale", "scale"), ("first_plant", "from")):
        if g[key] != _GENERATOR_DEFAULTS[key]:
            parts.append(f"{short}{g[key]:g}" if isinstance(g[key], float) else f"{short}{g[key]}")
    return Path(root) / "_".join(parts)


def open_dataset(folder: str | Path) -> DatasetPaths:
    """A folder of captures as it is (your own, or any dataset): its ``samples.csv`` and optional files.

    Nothing is generated, checked against a card or changed. ``measurements.csv`` (the manual
    reference) and ``truth.csv`` are optional; so are the label files of the captures (the
    ``labels`` column of ``samples.csv``).

    Parameters
    ----------
    folder : str or Path
        The folder holding ``samples.csv`` (layout: ``data_manifests/CONTRACT.md``).

    Returns
    -------
    DatasetPaths
        With ``measurements`` and ``truth`` None where the folder has none, ``built`` False.

    Raises
    ------
    DataFileError
        ``folder/samples.csv`` does not exist.
    """
    folder = Path(folder)
    if not (folder / "samples.csv").is_file():
        raise DataFileError(f"{folder / 'samples.csv'}: not found; a dataset folder holds a samples.csv "
                            "(data_manifests/CONTRACT.md; sunkit import realsense writes one)")
    return _paths(folder, built=False)


def describe_dataset(data: DatasetPaths) -> str:
    """One line on what a dataset holds, for a notebook or a log.

    Parameters
    ----------
    data : DatasetPaths
        What :func:`ensure_dataset` or :func:`open_dataset` returned.

    Returns
    -------
    str
        ``"3 plants, 6 captures (6 labelled) in FOLDER; reference measurements.csv: yes; truth.csv:
        no"``, with ``(made now)`` after the folder when :func:`ensure_dataset` just generated it.

    Raises
    ------
    ManifestError
        ``samples.csv`` is unreadable or lacks a required column.
    """
    samples = read_samples(data.samples, strict=False)
    labelled, plants, captures = int((samples["labels"] != "").sum()), samples["plant_id"].nunique(), len(samples)
    return (f"{plants} plant{'s' * (plants != 1)}, {captures} capture{'s' * (captures != 1)} ({labelled} labelled) in "
            f"{data.folder}{' (made now)' if data.built else ''}; reference measurements.csv: "
            f"{'yes' if data.measurements else 'no'}; truth.csv: {'yes' if data.truth else 'no'}")
