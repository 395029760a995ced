"""Small command-line items: ``sunkit --version``, ``sunkit evaluate`` on plant IDs that do not match,
R2 for fewer than three plants, and ``--help`` defaults shown as values."""

from __future__ import annotations

import re
from importlib.metadata import version

import pytest
from typer.testing import CliRunner

import sunkit
from sunkit.cli import app
from sunkit.errors import ManifestError
from sunkit.evaluation import evaluate_run, format_summary

runner = CliRunner()


def _tables(tmp_path, predicted: dict[str, tuple[float, float]], reference: dict[str, tuple[float, float]]):
    plants = tmp_path / "plants.csv"
    plants.write_text("plant_id,diameter_mm,thickness_mm\n"
                      + "".join(f"{p},{d},{t}\n" for p, (d, t) in predicted.items()))
    meas = tmp_path / "measurements.csv"
    meas.write_text("plant_id,diameter_mm_1,thickness_mm_1\n"
                    + "".join(f"{p},{d},{t}\n" for p, (d, t) in reference.items()))
    return plants, meas


def test_version_prints_the_package_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0
    assert res.output == f"sunkit {sunkit.__version__}\n" == f"sunkit {version('sunkit')}\n"


def test_evaluate_zero_matches_is_one_line_with_the_leading_zero_hint(tmp_path):
    plants, meas = _tables(tmp_path, {"017": (200.0, 30.0), "018": (180.0, 28.0)},
                           {"17": (201.0, 31.0), "18": (179.0, 27.5)})
    res = runner.invoke(app, ["evaluate", str(plants), str(meas), "--out", str(tmp_path / "eval")])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sunkit: error: ")
    assert "share no plant_id" in lines[0] and "2 would match without their leading zeros" in lines[0]
    assert "'017'" in lines[0] and "'17'" in lines[0]
    assert not (tmp_path / "eval").exists()


def test_evaluate_run_zero_matches_without_a_near_match_still_says_ids_are_text(tmp_path):
    plants, meas = _tables(tmp_path, {"a1": (200.0, 30.0)}, {"b1": (201.0, 31.0)})
    with pytest.raises(ManifestError, match=r"share no plant_id \(1 vs 1 plants\): e\.g\. 'a1' vs 'b1'.*'017' is not '17'"):
        evaluate_run(plants, meas, tmp_path / "eval", n_boot=0, report=False)


def test_evaluate_run_zero_matches_with_truth_is_refused(tmp_path):
    plants, meas = _tables(tmp_path, {"p1": (200.0, 30.0)}, {"p1": (201.0, 31.0)})
    truth = tmp_path / "truth.csv"
    truth.write_text("plant_id,diameter_mm,thickness_mm\nq1,200,30\n")
    with pytest.raises(ManifestError, match=r"truth\.csv share no plant_id"):
        evaluate_run(plants, meas, tmp_path / "eval", truth_csv=truth, n_boot=0, report=False)


@pytest.mark.parametrize("n", [1, 2])
def test_format_summary_says_r2_is_not_available_below_three_plants(tmp_path, n):
    pairs = {f"p{i}": (180.0 + 10 * i, 30.0 + i) for i in range(n)}
    plants, meas = _tables(tmp_path, pairs, {k: (d + 1.0, t - 0.5) for k, (d, t) in pairs.items()})
    lines = format_summary(evaluate_run(plants, meas, tmp_path / "eval", n_boot=0, report=False))
    assert len(lines) == 2
    for line in lines:
        assert "R2 n/a (n<3)" in line and "nan" not in line.lower() and f"n={n:3d}" in line
    assert "MAE=1.00 mm" in lines[0] and "MAE=0.50 mm" in lines[1]


def test_format_summary_prints_r2_from_three_plants(tmp_path):
    pairs = {"p1": (170.0, 28.0), "p2": (200.0, 32.0), "p3": (230.0, 41.0)}
    ref = {"p1": (171.0, 28.0), "p2": (199.0, 33.0), "p3": (230.0, 40.0)}
    plants, meas = _tables(tmp_path, pairs, ref)
    metrics = evaluate_run(plants, meas, tmp_path / "eval", n_boot=0, report=False)
    lines = format_summary(metrics)
    r2 = float(metrics.loc[(metrics.trait == "diameter") & (metrics.interval == "overall"), "r2"].iloc[0])
    assert f"R2={r2:.4f}" in lines[0] and "n/a" not in lines[0]


def _help(command: list[str]) -> str:
    """The ``--help`` text without its line wrapping and box drawing (words run together)."""
    res = runner.invoke(app, [*command, "--help"])
    assert res.exit_code == 0, res.output
    return re.sub(r"[\s\u2500-\u257f]+", "", res.output)


@pytest.mark.parametrize("command", [["import", "coco"], ["import", "realsense"], ["import", "intrinsics"],
                                     ["synth"], ["synth-crops"], ["demo"], ["dataset", "build"]])
def test_help_of_the_import_and_data_commands_shows_values_not_python_names(command):
    assert not re.search(r"sunkit\.\w+\.|[A-Z]\w+Config\.|[A-Z]\w+Recipe", _help(command))


def test_help_shows_the_import_defaults():
    assert "[default:disc_surface=disc_surface,disc_edge=disc_edge]" in _help(["import", "coco"])
    assert "[default:5]" in _help(["import", "realsense"])

