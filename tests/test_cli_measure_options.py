"""``sunkit measure``: the options the Python API has reach run_measure (--config, the segmentation
options with --masks model, --device, --threads), and impossible combinations fail with one line."""

import pytest
from batch_helpers import dataset  # noqa: F401  (fixture)
from typer.testing import CliRunner

import sunkit.batch as batch
from sunkit.cli import app
from sunkit.measure.config import MeasureConfig
from sunkit.seg.predict_config import PredictConfig

runner = CliRunner()


@pytest.fixture
def seen(monkeypatch):
    calls = {}

    def fake(samples, out, **kw):
        import pandas as pd

        calls.update(kw)
        return pd.DataFrame({"status": ["ok"]}), pd.DataFrame()  # no plants: no report to write

    monkeypatch.setattr(batch, "run_measure", fake)
    return calls


def test_measure_passes_the_segmentation_options_and_device(seen, tmp_path):
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--conf", "0.3", "--no-flip-tta",
                              "--mask-threshold", "0.5", "--mask-threshold", "0.7", "--edge-weights", "none",
                              "--backend", "torch", "--device", "cpu", "--threads", "3"])
    assert res.exit_code == 0, res.output
    assert seen["predict"] == PredictConfig(conf=0.3, flip_tta=False, mask_threshold=(0.5, 0.7), edge_weights=None,
                                            backend="torch")
    assert (seen["device"], seen["threads"], seen["masks"]) == ("cpu", 3, "model")
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path)])
    assert res.exit_code == 0 and seen["predict"] == PredictConfig() and seen["threads"] is None


def test_measure_config_file_sets_measure_config_fields(seen, tmp_path):
    cfg = tmp_path / "m.yaml"
    cfg.write_text("axis_search_points: 1234\n")
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--masks", "labels", "--config", str(cfg)])
    assert res.exit_code == 0, res.output
    assert seen["config"] == MeasureConfig.for_masks("labels", axis_search_points=1234) and seen["predict"] is None
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--config", str(cfg)])
    assert res.exit_code == 0 and seen["config"] == MeasureConfig.for_masks("model", axis_search_points=1234)


def test_measure_config_and_option_errors_are_one_line(seen, tmp_path):
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--config", str(tmp_path / "absent.yaml")])
    assert res.exit_code == 2 and "absent.yaml: measurement config file not found" in res.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1\n")
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--config", str(bad)])
    assert res.exit_code == 2 and "bad.yaml: not a YAML or JSON file" in res.output
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--masks", "labels", "--backend", "torch"])
    assert res.exit_code == 2 and "--backend" in res.output and "--masks model" in res.output
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--backend", "tpu"])
    assert res.exit_code == 2 and "backend" in res.output and "Traceback" not in res.output


def test_measure_help_shows_default_values_not_python_names():
    import typer

    command = typer.main.get_command(app).commands["measure"]
    helps = {p.name: p.help or "" for p in command.params}
    assert "Default: 0.25" in helps["conf"] and "Default: onnx" in helps["backend"]
    assert "Default: 0.5 0.6" in helps["mask_threshold"]
    assert not any("PredictConfig" in h or "sunkit." in h for h in helps.values())
    assert runner.invoke(app, ["measure", "--help"]).exit_code == 0


def test_measure_writes_the_run_report_and_clouds(dataset, tmp_path):  # noqa: F811
    out = tmp_path / "out"
    res = runner.invoke(app, ["measure", str(dataset), "--out", str(out), "--masks", "labels", "--quiet",
                              "--save-clouds"])
    assert res.exit_code == 0, res.output
    page = (out / "report.html").read_text()
    assert "The run" in page and "p3" in page and "sunkit evaluate" in page
    assert {p.name for p in (out / "clouds").glob("1*.ply")} >= {"1.ply", "1_disc_surface.ply"}
    none = tmp_path / "none"
    assert runner.invoke(app, ["measure", str(dataset), "--out", str(none), "--masks", "labels", "--quiet",
                               "--no-report"]).exit_code == 0
    assert not (none / "report.html").exists() and not (none / "clouds").exists()


def test_evaluate_takes_intervals_and_truth(monkeypatch, tmp_path):
    import pandas as pd

    import sunkit.evaluation as evaluation
    from sunkit.stats.intervals import parse_intervals

    seen = {}

    def fake(plants, measurements, out, **kw):
        seen.update(kw)
        return pd.DataFrame({"trait": ["diameter"], "interval": ["overall"], "n": [5], "r2": [0.9], "mae": [1.0],
                             "rmse": [1.2], "mape": [0.5]})

    monkeypatch.setattr(evaluation, "evaluate_run", fake)
    res = runner.invoke(app, ["evaluate", "p.csv", "m.csv", "--out", str(tmp_path), "--intervals",
                              "diameter=150,200;thickness=", "--truth", "t.csv"])
    assert res.exit_code == 0, res.output
    assert seen["intervals"] == parse_intervals("diameter=150,200;thickness=") and str(seen["truth_csv"]) == "t.csv"
    res = runner.invoke(app, ["evaluate", "p.csv", "m.csv", "--out", str(tmp_path), "--intervals", "diameter=a"])
    assert res.exit_code == 2 and "must be numbers" in res.output


def test_measure_summary_counts_withheld_thicknesses(monkeypatch, tmp_path):
    import pandas as pd

    views = pd.DataFrame({"view": ["front", "side", "side"], "status": ["ok", "ok", "failed"],
                          "thickness_mm": [float("nan"), float("nan"), float("nan")]})
    monkeypatch.setattr(batch, "run_measure", lambda *a, **k: (views, pd.DataFrame()))
    res = runner.invoke(app, ["measure", "s.csv", "--out", str(tmp_path), "--masks", "labels"])
    assert res.exit_code == 0
    assert "(1 failed, 1 side views without a thickness (withheld: see flags))" in res.output
