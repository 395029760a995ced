"""Provenance records: file hashes, parameters, versions, git revision, atomic JSON."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess

import pytest

import sunkit
from sunkit.provenance import PROVENANCE_NAME, collect, git_revision, hash_file, hash_files, write_provenance


def test_hash_file_matches_hashlib_across_chunks(tmp_path):
    path = tmp_path / "blob.bin"
    data = bytes(range(256)) * 5000  # 1.28 MB: several chunks
    path.write_bytes(data)
    assert hash_file(path, chunk_bytes=4096) == hashlib.sha256(data).hexdigest()


def test_hash_files_missing_file_is_none(tmp_path):
    good = tmp_path / "a.txt"
    good.write_text("a")
    hashes = hash_files([good, tmp_path / "missing.png", good, ""])
    assert hashes == {str(good): hashlib.sha256(b"a").hexdigest(), str(tmp_path / "missing.png"): None}


@dataclasses.dataclass(frozen=True)
class _Config:
    voxel_mm: float = 2.0
    range_mm: tuple[float, float] = (50.0, 400.0)
    limit: float = float("nan")


def test_collect_records_inputs_parameters_weights_and_versions(tmp_path):
    manifest = tmp_path / "samples.csv"
    manifest.write_text("plant_id\n")
    weights = tmp_path / "model.pt"
    weights.write_bytes(b"weights")
    record = collect(
        inputs={"manifest": manifest},
        parameters=_Config(),
        weights=weights,
        command=["sunkit", "measure", "a b"],
        started_at="2026-01-01T00:00:00Z",
    )
    assert record["inputs"]["manifest"] == {str(manifest): hash_file(manifest)}
    assert record["parameters"] == {"voxel_mm": 2.0, "range_mm": [50.0, 400.0], "limit": None}
    assert record["weights"] == {"path": str(weights), "sha256": hashlib.sha256(b"weights").hexdigest()}
    assert record["command"] == "sunkit measure 'a b'"
    assert record["sunkit_version"] == sunkit.__version__
    assert set(record["versions"]) >= {"python", "numpy", "open3d"}
    assert record["versions"]["numpy"]
    assert record["started_at"] == "2026-01-01T00:00:00Z" and record["finished_at"] is None


def test_git_revision_none_outside_a_checkout(tmp_path):
    assert git_revision(tmp_path) is None


def test_git_revision_of_a_checkout(tmp_path):
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    try:
        subprocess.run([*git, "init", "-q"], check=True, capture_output=True)
        (tmp_path / "f.txt").write_text("x")
        subprocess.run([*git, "add", "f.txt"], check=True, capture_output=True)
        subprocess.run([*git, "commit", "-q", "-m", "m"], check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("git is not usable here")
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    assert git_revision(tmp_path) == {"revision": head, "dirty": False}
    (tmp_path / "f.txt").write_text("changed")
    assert git_revision(tmp_path)["dirty"] is True


def test_write_provenance_writes_sorted_json_and_no_temp_file(tmp_path):
    path = write_provenance(tmp_path / "out", parameters={"b": 1, "a": 2}, command="x")
    assert path == tmp_path / "out" / PROVENANCE_NAME
    text = path.read_text()
    assert json.loads(text)["parameters"] == {"a": 2, "b": 1}
    assert text.index('"command"') < text.index('"parameters"')  # keys sorted
    assert [p.name for p in path.parent.iterdir()] == [PROVENANCE_NAME]


def test_write_provenance_record_and_keywords_exclusive(tmp_path):
    with pytest.raises(TypeError, match="either a record"):
        write_provenance(tmp_path, {"a": 1}, command="x")
