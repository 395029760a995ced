"""sunkit.report: self-contained HTML."""

import re

import numpy as np
import pandas as pd

from sunkit.report import agreement_figures, write_report
from sunkit.stats import metrics_table, pairs_table


def _pairs():
    rng = np.random.default_rng(1)
    ids = [f"P{i}" for i in range(12)]
    ref = pd.DataFrame({"plant_id": ids, "diameter_mm": rng.uniform(150, 240, 12),
                        "thickness_mm": rng.uniform(22, 45, 12)})
    pred = ref.assign(diameter_mm=ref["diameter_mm"] + rng.normal(0, 2, 12),
                      thickness_mm=ref["thickness_mm"] + rng.normal(0, 1, 12))
    return pairs_table(pred, ref)


def test_write_report_inlines_plotly_once(tmp_path):
    pairs = _pairs()
    path = write_report(tmp_path / "report.html", pairs=pairs, metrics=metrics_table(pairs))
    text = path.read_text(encoding="utf-8")
    # the bundle is inline and no script is fetched from elsewhere (plotly.js holds a topojson URL
    # for geo maps, which these figures do not use)
    assert text.count("plotly.js v") == 1 and re.search(r"<script[^>]*\ssrc=", text) is None


def test_write_report_contains_every_figure(tmp_path):
    pairs = _pairs()
    text = write_report(tmp_path / "r.html", pairs=pairs, metrics=metrics_table(pairs)).read_text()
    for key in agreement_figures(pairs):
        assert f'id="fig-{key}"' in text


def test_write_report_same_inputs_same_bytes(tmp_path):
    pairs = _pairs()
    a = write_report(tmp_path / "a.html", pairs=pairs, metrics=metrics_table(pairs)).read_bytes()
    b = write_report(tmp_path / "b.html", pairs=pairs, metrics=metrics_table(pairs)).read_bytes()
    assert a == b


def test_agreement_figures_five_per_trait():
    assert len(agreement_figures(_pairs())) == 10
