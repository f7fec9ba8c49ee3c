"""granlog.plotting: the fixed-layout helpers and the tick labels of the log axes."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from granlog.plotting import _power_label, _symlog_y, figure, margins  # noqa: E402


@pytest.mark.parametrize("v, text", [(1e-4, "10⁻⁴"), (-1e-3, "−10⁻³"), (0.0, "0"),
                                     (2e5, "2×10⁵"), (1e6, "10⁶"), (5e-7, "5×10⁻⁷"),
                                     (1.0, "10⁰")])
def test_power_labels_are_plain_text(v, text):
    assert _power_label(v) == text


def test_margins_are_inches_whatever_the_figure_size():
    for w, h in ((4.0, 3.0), (15.0, 6.4)):
        fig = figure(figsize=(w, h), layout=None)
        fig.subplots(2, 3)
        margins(fig, left=0.7, right=0.2, bottom=0.5, top=0.4, wspace=0.5, hspace=0.3)
        sp = fig.subplotpars
        assert sp.left * w == pytest.approx(0.7) and (1 - sp.right) * w == pytest.approx(0.2)
        assert sp.bottom * h == pytest.approx(0.5) and (1 - sp.top) * h == pytest.approx(0.4)
        # matplotlib's wspace is a fraction of the mean panel width
        panel = (w - 0.9 - 2 * 0.5) / 3
        assert sp.wspace * panel == pytest.approx(0.5)


def test_symlog_ticks_cover_the_data_outside_the_linear_part():
    fig = figure(figsize=(3.0, 3.0), layout=None)
    ax = fig.subplots()
    _symlog_y(ax, 2e-7, np.array([3e-7, -4e-4, 2e-3]))
    ticks = np.array(ax.yaxis.get_major_locator()())
    assert 0.0 in ticks and ticks.max() == pytest.approx(1e-3)
    pos = ticks[ticks > 0]
    assert pos.min() >= 2e-7 and len(pos) <= 3  # at most three decades a side, none inside
    np.testing.assert_allclose(np.sort(-ticks[ticks < 0]), pos)
