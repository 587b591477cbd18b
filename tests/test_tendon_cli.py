"""`tendax tendon curves`: files written and the numbers in them [M12 Figs. 2-3]."""

import numpy as np
import pytest

from tendax.cli import main


@pytest.fixture(scope="module")
def curves(tmp_path_factory):
    out = tmp_path_factory.mktemp("tendon")
    assert main(["tendon", "curves", "--out", str(out)]) == 0
    return out, dict(np.load(out / "curves.npz"))


def test_files_written(curves):
    out, _ = curves
    for name in ("curves.npz", "summary.json", "stress_strain.png", "force_stiffness.png",
                 "hysteresis.png", "slides.png", "training.png"):
        assert (out / name).stat().st_size > (100 if name.endswith("json") else 1000), name


def test_curve_numbers(curves):
    out, d = curves
    import json

    summary = json.loads((out / "summary.json").read_text())
    # MODELS.md §2: initial stiffness about 1/29 of the straight one (+-3 %).
    np.testing.assert_allclose(1 / summary["initial_over_linear"], 29.0, rtol=0.03)
    # eq. 11 for the cat soleus: 21.84 N/mm (printed digits).
    np.testing.assert_allclose(d["k_lin"][0], 21.84e3, rtol=5e-4)
    k = d["fs_stiffness"]
    assert np.all(np.diff(k, axis=1) > 0) and np.all(k < d["k_lin"][:3, None])
    # Hysteresis: 0 at eta_t = 0, increasing, 10-30 % over eta_t in [2, 6] N s/m.
    h, eta = d["eta_hysteresis"], d["eta_values"]
    assert h[0] == 0 and np.all(np.diff(h) > 0)
    assert 0.10 < h[eta == 2.0][0] < h[eta == 6.0][0] < 0.30
    # Slides: less collagen, more strain at the same stress; 0 at the reference 50 %.
    inc = d["vf_increase"]
    np.testing.assert_allclose(inc[-1], 0.0, atol=1e-9)
    assert np.all(np.diff(inc, axis=0) < 0)
    # Regions ordered: toe ends before the heel, both near pi^2 r_a^2 = 5.6 %.
    assert 0.02 < d["toe_end"] < np.pi**2 * 0.075**2 < d["heel_end"] < 0.08


def test_bad_preset_exits():
    with pytest.raises(SystemExit):
        main(["tendon", "curves", "--preset", "horse"])
