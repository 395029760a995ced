"""A full disk or an unwritable folder ends a command with one line naming the path, and a resumed run
after it writes the uninterrupted bytes."""

import errno

from batch_helpers import dataset, table_bytes  # noqa: F401  (fixture)
from typer.testing import CliRunner

import sunkit.batch.observations as batch_run  # where the tables are written
from sunkit.cli import app

runner = CliRunner()


def test_a_full_disk_is_one_line_and_resume_completes_the_run(dataset, tmp_path, monkeypatch):  # noqa: F811
    out = tmp_path / "out"
    real = batch_run.write_atomic

    def full(path, text):
        if path.name == "plants.csv":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, text)

    monkeypatch.setattr(batch_run, "write_atomic", full)
    res = runner.invoke(app, ["measure", str(dataset), "--out", str(out), "--masks", "labels", "--quiet"])
    assert res.exit_code == 2
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.startswith("sunkit: error:")]
    assert len(lines) == 1 and f"{out / 'plants.csv'}: No space left on device" in lines[0]
    monkeypatch.setattr(batch_run, "write_atomic", real)  # space freed
    res = runner.invoke(app, ["measure", str(dataset), "--out", str(out), "--masks", "labels", "--quiet", "--resume"])
    assert res.exit_code == 0, res.output
    fresh = tmp_path / "fresh"
    assert runner.invoke(app, ["measure", str(dataset), "--out", str(fresh), "--masks", "labels", "--quiet"]).exit_code == 0
    assert table_bytes(out) == table_bytes(fresh)


def test_an_unwritable_output_folder_is_one_line(dataset, tmp_path):  # noqa: F811
    blocker = tmp_path / "file"
    blocker.write_text("a file where the output folder should go")
    res = runner.invoke(app, ["measure", str(dataset), "--out", str(blocker / "out"), "--masks", "labels", "--quiet"])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert str(blocker) in res.output and "sunkit: error:" in res.output
