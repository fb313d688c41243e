"""Set indicators: hypervolume, non-dominated filtering, ASF picks, utilities."""

from __future__ import annotations

import numpy as np
import pytest

from assistive_arm_gym.evaluation.indicators import asf_pick, expected_utility, hypervolume, linear_utility, weight_spread
from assistive_arm_gym.sim.objectives import OBJECTIVE_SCALES


def test_hypervolume_asf_and_expected_utility():
    scale, ref = np.ones(3), np.ones(3)
    assert hypervolume([[0.5, 0.5, 0.5]], scale, ref) == pytest.approx(0.125)
    assert hypervolume([[0.5, 0.5, 0.5], [1.5, 0.0, 0.0]], scale, ref) == pytest.approx(0.125)
    assert hypervolume(np.zeros((0, 3)), scale, ref) == 0.0
    assert hypervolume([[100.0, 0.5, 1.0]], [200.0, 1.0, 2.0], ref) == pytest.approx(0.125)
    F = np.array([[10.0, 0.10, 1.0], [100.0, 0.01, 1.0], [100.0, 0.10, 0.1]])  # fast / straight / smooth
    scales = OBJECTIVE_SCALES
    assert [asf_pick(F, w, scales) for w in ([1, 0, 0], [0, 1, 0], [0, 0, 1])] == [0, 1, 2]
    assert asf_pick(F, [0.8, 0.1, 0.1], scales) == 0
    W = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    u = linear_utility(F, W, scales)
    np.testing.assert_allclose(u[:, 0], [-0.1, -1.0])
    assert expected_utility(F, F, W, scales) == pytest.approx((-0.1 + -0.1) / 2)
    # Choosing on other numbers than those scored: the user picks policy 0 for time, but it scores 0.5 there.
    scored = F.copy()
    scored[0, 0] = 50.0
    assert expected_utility(F, scored, W, scales) == pytest.approx((-0.5 + -0.1) / 2)
    assert len(weight_spread(12)) == 91 and np.allclose(weight_spread(4).sum(axis=1), 1)
    with pytest.raises(ValueError, match="shape"):
        hypervolume([[1.0, 2.0]], scale, ref)
    with pytest.raises(ValueError, match="weights"):
        asf_pick(F, [-1, 1, 1])
