"""Table 3's figures (smaexp.analysis.table3): hand values and invariants."""

from __future__ import annotations

import numpy as np
import pytest

from smaexp.analysis.table3 import TABLE3, weight_features


def test_table3_figures_by_hand():
    f = weight_features(TABLE3)
    assert f["theta11"] == 37.4057
    assert f["top"] == pytest.approx(sum(TABLE3[i, j] for i in range(10) for j in range(9)), abs=1e-9)
    assert f["top"] == pytest.approx(54.80, abs=0.01)   # docs/thesis-rig.md
    assert f["npos"] == 45
    assert f["width"] > 0                              # Fig. 27: counter-clockwise
    assert f["rise_at_2"] == pytest.approx(37.4057, abs=1e-6)  # theta_11 is on from 2 mm


def test_figures_scale_with_the_weights():
    """The KP model is linear in its weights: twice the weights, twice every temperature figure."""
    f1, f2 = weight_features(TABLE3), weight_features(2 * TABLE3)
    for k in ("theta11", "top", "slope", "width"):
        assert f2[k] == pytest.approx(2 * f1[k], rel=1e-9)


def test_needs_a_ten_by_ten_matrix():
    with pytest.raises(ValueError, match="10 x 10"):
        weight_features(np.zeros((5, 5)))
