import numpy as np
import pytest

from sunkit.errors import DataFileError, ManifestError
from sunkit.io import read_measurements, read_samples, write_samples

HEADER = "plant_id,view,color,depth,intrinsics,labels,split,site\n"


def _write(tmp_path, body, header=HEADER, name="samples.csv"):
    p = tmp_path / name
    p.write_text(header + body)
    return p


def test_read_samples_resolves_paths_relative_to_csv(tmp_path):
    (tmp_path / "sub").mkdir()
    p = _write(tmp_path / "sub", "p1,front,c.png,d.png,i.json,,train,A\n", name="s.csv")
    df = read_samples(p)
    assert df.loc[0, "color"] == str((tmp_path / "sub" / "c.png").resolve())
    assert df.loc[0, "labels"] == "" and df.loc[0, "row"] == 1
    assert df.loc[0, "site"] == "A"


def test_read_samples_missing_required_column(tmp_path):
    p = _write(tmp_path, "p1,front,c.png,d.png\n", header="plant_id,view,color,depth\n")
    with pytest.raises(ManifestError, match=r"samples\.csv: missing required column\(s\) intrinsics"):
        read_samples(p)


def test_read_samples_unknown_view_names_row(tmp_path):
    p = _write(tmp_path, "p1,front,c,d,i,,,\np1,top,c,d,i,,,\n")
    with pytest.raises(ManifestError, match=r"row 2: view must be one of front, side, got 'top'"):
        read_samples(p)


def test_read_samples_duplicate_plant_view(tmp_path):
    p = _write(tmp_path, "p1,front,c,d,i,,,\np1,front,c2,d2,i2,,,\n")
    with pytest.raises(ManifestError, match=r"row 2: duplicate \(plant_id, view\) = \(p1, front\); first at row 1"):
        read_samples(p)


def test_read_samples_lenient_marks_rows_and_keeps_others(tmp_path):
    p = _write(tmp_path, "p1,front,c,d,i,,,\np1,top,c,d,i,,,\np2,side,c,d,i,,,\n")
    df = read_samples(p, strict=False)
    assert list(df["row_error"] != "") == [False, True, False]


def test_read_samples_missing_file(tmp_path):
    with pytest.raises(DataFileError, match="samples manifest not found"):
        read_samples(tmp_path / "none.csv")


def test_write_samples_makes_paths_relative(tmp_path):
    p = _write(tmp_path, "p1,front,cap/c.png,cap/d.png,cap/i.json,cap/l.txt,test,A\n")
    df = read_samples(p)
    (tmp_path / "out").mkdir()
    write_samples(df, tmp_path / "out" / "samples.csv")
    text = (tmp_path / "out" / "samples.csv").read_text()
    assert "../cap/c.png" in text and "row" not in text.splitlines()[0].split(",")
    back = read_samples(tmp_path / "out" / "samples.csv")
    assert back.loc[0, "color"] == df.loc[0, "color"]


def test_read_measurements_means_and_spread(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("plant_id,diameter_mm_1,diameter_mm_2,diameter_mm_3,thickness_mm_1,thickness_mm_2\n"
                 "a,200,202,204,30,\nb,150,,,20,22\n")
    m = read_measurements(p)
    assert m.loc[0, "diameter_mm"] == pytest.approx(202.0)
    assert m.loc[0, "diameter_sd_mm"] == pytest.approx(2.0)
    assert m.loc[0, "thickness_n"] == 1 and np.isnan(m.loc[0, "thickness_sd_mm"])
    assert m.loc[1, "thickness_mm"] == pytest.approx(21.0)


def test_read_measurements_single_columns(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("plant_id,diameter_mm,thickness_mm\na,180.5,33\n")
    m = read_measurements(p)
    assert m.loc[0, "diameter_mm"] == 180.5 and m.loc[0, "diameter_n"] == 1


def test_read_measurements_bad_number_names_row_and_column(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("plant_id,diameter_mm_1\na,200\nb,twenty\n")
    with pytest.raises(ManifestError, match=r"m\.csv, row 2: column diameter_mm_1 must be a number, got 'twenty'"):
        read_measurements(p)
