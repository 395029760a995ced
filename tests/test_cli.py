import subprocess
import sys

from typer.testing import CliRunner

from sunkit.cli import app

runner = CliRunner()


def test_cli_help_lists_contract_commands():
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0
    for cmd in ("synth", "segment", "measure", "evaluate", "model-info"):
        assert cmd in res.output


def test_cli_manifest_missing_column_is_one_line_no_traceback(tmp_path):
    p = tmp_path / "samples.csv"
    p.write_text("plant_id,view,color\np1,front,c.png\n")
    proc = subprocess.run([sys.executable, "-m", "sunkit.cli", "measure", str(p), "--out", str(tmp_path / "o"),
                           "--masks", "labels", "-q"], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "missing required column(s) depth, intrinsics" in lines[0]


def test_cli_missing_manifest_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sunkit.cli", "dataset", "verify", str(tmp_path), "--card", "demo"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("sunkit: error: ") and "samples.csv: not found" in proc.stderr


def test_cli_synth_workers_give_the_same_bytes(tmp_path):
    import hashlib

    def digest(folder):
        return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(folder.rglob("*")) if p.is_file()}

    for name, extra in (("one", []), ("two", ["--workers", "2"])):
        res = runner.invoke(app, ["synth", str(tmp_path / name), "--plants", "2", "--seed", "5", "--camera", "d435",
                                  "-q", *extra])
        assert res.exit_code == 0, res.output
    one, two = digest(tmp_path / "one"), digest(tmp_path / "two")
    assert len(one) > 8 and one == two


def test_cli_segment_records_flip_and_mask_thresholds(tmp_path):
    import json

    from sunkit.seg.predict_config import PredictConfig
    from sunkit.synth import generate_dataset

    defaults = PredictConfig()

    data = generate_dataset(tmp_path / "d", n_plants=1, seed=3, camera="d435", progress=False).parent
    params = {}
    for name, extra in (("default", []), ("custom", ["--no-flip-tta", "--mask-threshold", "0.4",
                                                     "--mask-threshold", "0.7"])):
        res = runner.invoke(app, ["segment", str(data / "samples.csv"), "--out", str(tmp_path / name), "-q", *extra])
        assert res.exit_code == 0, res.output
        params[name] = json.loads((tmp_path / name / "provenance.json").read_text())["parameters"]
    assert params["default"]["flip_tta"] is defaults.flip_tta
    assert params["default"]["mask_threshold"] == list(defaults.mask_threshold)
    assert params["custom"]["flip_tta"] is False and params["custom"]["mask_threshold"] == [0.4, 0.7]
    bad = runner.invoke(app, ["segment", str(data / "samples.csv"), "--out", str(tmp_path / "bad"), "-q",
                              "--mask-threshold", "1.5"])
    assert bad.exit_code == 2 and "mask_threshold" in bad.output


def test_cli_measure_masks_default_is_the_library_default():
    import inspect

    from sunkit.batch import DEFAULT_MASKS, run_measure
    from sunkit.cli.measure import measure

    assert inspect.signature(measure).parameters["masks"].default == DEFAULT_MASKS
    assert inspect.signature(run_measure).parameters["masks"].default == DEFAULT_MASKS
    res = runner.invoke(app, ["measure", "--help"], env={"COLUMNS": "200"})
    assert f"[default: {DEFAULT_MASKS}]" in res.output


def test_cli_segment_exits_non_zero_when_nothing_succeeds(tmp_path):
    import pandas as pd

    pd.DataFrame([{"plant_id": "p1", "view": "side", "color": "gone.png", "depth": "gone_d.png",
                   "intrinsics": "gone.json", "labels": "", "split": "test"}]).to_csv(tmp_path / "s.csv", index=False)
    res = runner.invoke(app, ["segment", str(tmp_path / "s.csv"), "--out", str(tmp_path / "seg"), "-q"])
    assert res.exit_code == 1 and "no capture" in res.stderr
    assert (tmp_path / "seg" / "samples.csv").is_file()  # the failed row is still written, with its reason
