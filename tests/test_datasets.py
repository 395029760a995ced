import hashlib

import pytest

from sunkit.datasets import load_card, sha256_file, verify_dataset
from sunkit.errors import DataFileError, ValidationError


def _card(tmp_path, files, sha):
    p = tmp_path / "c.yaml"
    p.write_text(f"name: c\ndescription: test\ngenerator: {{n_plants: 1, seed: 0}}\nfiles: {files}\n"
                 f"samples_sha256: {sha}\n")
    return p


def _dataset(tmp_path):
    d = tmp_path / "ds"
    d.mkdir()
    (d / "samples.csv").write_text("plant_id,view,color,depth,intrinsics\n")
    (d / "x.txt").write_text("x")
    return d


def test_sha256_file_matches_hashlib(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"abc" * 1000)
    assert sha256_file(p, chunk=7) == hashlib.sha256(b"abc" * 1000).hexdigest()


def test_verify_dataset_accepts_matching_folder(tmp_path):
    d = _dataset(tmp_path)
    card = load_card(_card(tmp_path, 2, sha256_file(d / "samples.csv")))
    assert verify_dataset(d, card)["files"] == 2


def test_verify_dataset_reports_count_and_checksum(tmp_path):
    d = _dataset(tmp_path)
    card = load_card(_card(tmp_path, 3, "0" * 64))
    with pytest.raises(ValidationError, match=r"2 files, card 'c' expects 3; samples\.csv sha256"):
        verify_dataset(d, card)


def test_load_card_unknown_name_lists_known():
    with pytest.raises(DataFileError, match="dataset card not found"):
        load_card("no-such-card")


def test_load_card_requires_generator_seed(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("name: c\ndescription: d\ngenerator: {n_plants: 3}\n")
    with pytest.raises(ValidationError, match="at least n_plants and seed"):
        load_card(p)


@pytest.mark.parametrize("name", ["demo", "train", "benchmark"])
def test_shipped_cards_load(name):
    card = load_card(name)
    assert card.name == name and card.files and card.samples_sha256
