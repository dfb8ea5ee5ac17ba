"""The readings behind paper-notes 29-34, as physics (the slow ones run in python -m experiments.claims)."""

import numpy as np
import pytest

from ddmr_mj.core.config import ExperimentConfig
from ddmr_mj.core.params import paper_table1
from ddmr_mj.studies.claims import finite_time_claim, lyapunov_at_the_paper_start, wheel_diameter_inertia


def test_theta_e_is_finite_time_but_y_e_is_exponential():
    claim = finite_time_claim(ExperimentConfig())
    assert claim["theta_e_below_tolerance_at_s"] == pytest.approx(claim["eq35_theta_e_time_s"], abs=2e-3)
    assert claim["y_e_ratio_1s_to_2s"] == pytest.approx(np.exp(2.0), rel=1e-4)  # e^omega_d per second
    assert claim["y_e_ratio_2s_to_3s"] == pytest.approx(np.exp(2.0), rel=1e-4)


def test_corrected_law_is_only_almost_global():
    claim = lyapunov_at_the_paper_start(ExperimentConfig())
    assert all(row["V0"] > row["bound_2_over_k_y"] for row in claim["starts"])
    np.testing.assert_allclose(claim["error_rates_at_0_0_pi"], 0.0, atol=1e-9)  # (0, 0, pi) is an equilibrium


def test_table1_wheel_diameter_inertia_needs_a_one_metre_radius_of_gyration():
    wheel = wheel_diameter_inertia(paper_table1())
    assert wheel["radius_of_gyration_m"] == pytest.approx(1.0)
    assert wheel["solid_disc_I_m"] == pytest.approx(0.5 * 0.05**2 / 4)
