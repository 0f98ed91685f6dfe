import numpy as np
import pytest
from scipy import signal as sps

from suspension.model.params import CORNERS, VehicleParams
from suspension.model.road import preset
from suspension.simulation.engine import simulate
from suspension.simulation.metrics import metrics, ride_metrics, wk_filter, wk_sos

# ISO 2631-1:1997 Table 3, Wk weighting factors (x1000)
ISO_WK = {0.5: 418, 1.0: 482, 2.0: 531, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988,
          16.0: 768, 31.5: 405}


def test_wk_matches_iso_table():
    num, den = wk_filter()
    f = np.array(list(ISO_WK))
    _, h = sps.freqs(num, den, 2 * np.pi * f)
    np.testing.assert_allclose(np.abs(h) * 1000, list(ISO_WK.values()), rtol=0.01)


@pytest.mark.parametrize("dt", [1e-4, 5e-4, 1e-3, 4e-3])
def test_closed_form_wk_sections_are_scipys_bilinear_design(dt):
    # the closed-form bilinear transform of each biquad against scipy.signal designing the whole
    # filter (zeros, poles, gain of the degree-8 polynomial, bilinear_zpk, zpk2sos)
    z, p, k = sps.tf2zpk(*wk_filter())
    ref = sps.zpk2sos(*sps.bilinear_zpk(z, p, k, 1.0 / dt))
    sos = wk_sos(dt)
    assert sos.shape == (4, 6) and np.all(sos[:, 3] == 1.0)
    w = np.linspace(1e-4, 0.999 * np.pi, 2000)
    _, h_ref = sps.sosfreqz(ref, worN=w)
    _, h = sps.sosfreqz(sos, worN=w)
    np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-9 * np.abs(h_ref).max())
    x = np.random.default_rng(3).standard_normal(5000)
    np.testing.assert_allclose(sps.sosfilt(sos, x), sps.sosfilt(ref, x), rtol=0, atol=1e-9)


def test_weighted_rms_of_a_sine():
    dt = 1e-3
    t = np.arange(0, 20, dt)
    a = np.sin(2 * np.pi * 4.0 * t)
    m = ride_metrics(a[:, None], dt)
    # steady state: RMS = |Wk(4 Hz)| / sqrt(2), within the start-up transient
    assert m["wk_rms"][0] == pytest.approx(0.967 / np.sqrt(2), rel=0.02)


def test_metric_keys_and_values():
    m = metrics(simulate(VehicleParams(), preset("malevolent"), duration_s=2.0))
    assert m["bumpstop_contacts_FR"] >= 1
    assert m["time_tyre_off_s_FR"] >= 0
    assert m["rms_force_FR"] == 0 and m["actuator_energy_j_total"] == 0
    assert m["peak_deflection_FR"] == pytest.approx(m["peak_deflection_ratio_FR"] * 0.08)
    assert 0 < m["dynamic_tyre_load_ratio_FR"] < 1


def test_peak_dynamic_tyre_load_ratio_equals_the_recorded_tyre_load():
    """The compiled accumulator's peak |load - static| / static (every command's metric) against a
    direct computation from the recorded tyre load, on a bump that lifts wheels and loads them."""
    res = simulate(VehicleParams(), preset("malevolent"), duration_s=2.0)
    m = metrics(res)
    static = np.asarray(res.meta["static_tyre_load_n"], dtype=float).reshape(-1, 4)[0]
    load = res["tyre_load"][:, 0, :]
    direct = np.max(np.abs(load - static), axis=0) / static
    for i, c in enumerate(CORNERS):
        assert m[f"peak_dynamic_tyre_load_ratio_{c}"] == pytest.approx(direct[i], rel=1e-12)
    # a peak is at least the RMS, and this bump loads the front tyres well past static
    assert m["peak_dynamic_tyre_load_ratio_FR"] > m["dynamic_tyre_load_ratio_FR"]
    assert m["peak_dynamic_tyre_load_ratio_FR"] > 0.5
