"""granlog study fig2-calibration (quick): the pipeline and its files."""

from __future__ import annotations

import numpy as np
import pytest

import granlog
from granlog.cli import main
from granlog.fit.models import knight
from granlog.studies.calibration import FIG2_KNIGHT, fig2_curve

pytest.importorskip("matplotlib")


def test_fig2_curve_is_eq1_with_the_published_parameters():
    c = fig2_curve(5)
    t = np.geomspace(1.0, 1e6, 5)
    np.testing.assert_array_equal(c["time"], t)
    # Eq. (1) written out here: rho_inf - delta / (1 + G ln(1 + t / tau))
    p = FIG2_KNIGHT
    expect = p["rho_inf"] - p["delta_rho_inf"] / (1 + p["G"] * np.log1p(t / p["tau"]))
    np.testing.assert_allclose(c.values, expect, rtol=1e-14)
    np.testing.assert_allclose(knight(t, **p), expect, rtol=1e-14)


def test_study_quick_writes_its_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["study", "fig2-calibration", "--quick", "-o", str(out), "--no-progress"]) == 0
    for name in ("fig2-calibration.nc", "fig2-calibration.txt", "fig2-calibration.md",
                 "fig2-calibration.png", "fig2-curve.csv"):
        assert (out / name).stat().st_size > 0, name
    cal = granlog.open_archive(out / "fig2-calibration.nc", kind="calibration")
    assert cal.attrs["solver"] == "map" and list(cal["param"].values) == ["gamma", "D"]
    assert "origin = \"gap\"" in cal.attrs["scene_toml"]
    md = (out / "fig2-calibration.md").read_text()
    assert "from the paper's 1" in md and "granlog study fig2-calibration" in md
