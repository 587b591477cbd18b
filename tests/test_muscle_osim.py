"""`tendax.mtu.from_osim`: OpenSim model files read with plain XML parsing."""

import jax
import numpy as np
import pytest
from helpers import opensim_one_muscle

from tendax.mtu import OSIM_MUSCLES, DeGrooteTendon, MuscleTendonUnit, ThelenTendon, from_osim
from tendax.muscle import DeGrooteParams, ThelenParams

OSIM = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
  <Model name="one">
    <ForceSet name="forceset">
      <objects>
        <DeGrooteFregly2016Muscle name="soleus">
          <max_isometric_force>3549</max_isometric_force>
          <optimal_fiber_length>0.044</optimal_fiber_length>
          <tendon_slack_length>0.248</tendon_slack_length>
          <pennation_angle_at_optimal>0.4363</pennation_angle_at_optimal>
          <max_contraction_velocity>8</max_contraction_velocity>
          <fiber_damping>0.01</fiber_damping>
          <tendon_strain_at_one_norm_force>0.06</tendon_strain_at_one_norm_force>
        </DeGrooteFregly2016Muscle>
        <Thelen2003Muscle name="gastroc">
          <max_isometric_force>1500</max_isometric_force>
          <tendon_slack_length>0.39</tendon_slack_length>
          <FmaxTendonStrain>0.1</FmaxTendonStrain>
          <KshapeActive>0.5</KshapeActive>
          <Flen>1.8</Flen>
          <minimum_activation>0.02</minimum_activation>
        </Thelen2003Muscle>
        <Millard2012AccelerationMuscle name="millard_acc">
        </Millard2012AccelerationMuscle>
        <DeGrooteFregly2016Muscle name="rigid">
          <ignore_tendon_compliance>true</ignore_tendon_compliance>
        </DeGrooteFregly2016Muscle>
      </objects>
    </ForceSet>
  </Model>
</OpenSimDocument>
"""


@pytest.fixture
def osim_file(tmp_path):
    path = tmp_path / "one.osim"
    path.write_text(OSIM)
    return path


def test_reads_degroote(osim_file):
    unit = from_osim(osim_file, "soleus")
    assert isinstance(unit, MuscleTendonUnit)
    m, t = unit.muscle, unit.tendon
    assert isinstance(m, DeGrooteParams) and isinstance(t, DeGrooteTendon)
    assert (m.F_max, m.l_opt, m.alpha_opt, m.v_max, m.beta) == (3549.0, 0.044, 0.4363, 8.0,
                                                                 0.01)
    assert (t.l_s, t.eps0) == (0.248, 0.06)
    # Absent properties: OpenSim's defaults.
    d = DeGrooteParams()
    assert (m.tau_a, m.tau_d, m.b, m.a_0, m.e0, m.width_scale) == (
        d.tau_a, d.tau_d, d.b, d.a_0, d.e0, d.width_scale)


def test_reads_thelen(osim_file):
    unit = from_osim(osim_file, "gastroc")
    m, t = unit.muscle, unit.tendon
    assert isinstance(m, ThelenParams) and isinstance(t, ThelenTendon)
    assert (m.F_max, m.gamma, m.F_len, m.a_min) == (1500.0, 0.5, 1.8, 0.02)
    assert (t.l_s, t.eps0) == (0.39, 0.1)
    d = ThelenParams()  # absent properties: OpenSim's defaults
    assert (m.l_opt, m.e0, m.k_pe, m.A_f, m.fv_threshold, m.tau_a, m.tau_d, m.a_0) == (
        d.l_opt, d.e0, d.k_pe, d.A_f, d.fv_threshold, d.tau_a, d.tau_d, d.a_0)


def test_thelen_defaults_are_opensims():
    """Every mapped property's OpenSim 4.6 default equals the tendax field default."""
    osim = pytest.importorskip("opensim")
    m = osim.Thelen2003Muscle()
    table = OSIM_MUSCLES["Thelen2003Muscle"]
    for part, cls in (("muscle", ThelenParams), ("tendon", ThelenTendon)):
        d = cls()
        for prop, field in table[part].items():
            theirs = float(m.getPropertyByName(prop).toString())
            assert float(getattr(d, field)) == pytest.approx(theirs, rel=1e-6), prop


def test_errors(osim_file, tmp_path):
    with pytest.raises(ValueError, match=r"no muscle named 'tibialis'.*soleus.*gastroc"):
        from_osim(osim_file, "tibialis")
    with pytest.raises(ValueError, match=r"Millard2012AccelerationMuscle.*DeGrooteFregly2016"):
        from_osim(osim_file, "millard_acc")
    with pytest.raises(ValueError, match="ignore_tendon_compliance"):
        from_osim(osim_file, "rigid")
    with pytest.raises(ValueError, match="no such file"):
        from_osim(tmp_path / "missing.osim", "soleus")
    bad = tmp_path / "bad.osim"
    bad.write_text(OSIM.replace("<max_contraction_velocity>8<", "<max_contraction_velocity>x<"))
    with pytest.raises(ValueError, match="max_contraction_velocity"):
        from_osim(bad, "soleus")


def test_file_written_by_opensim(tmp_path):
    """A model printed by OpenSim itself (only non-default properties are written)."""
    osim = pytest.importorskip("opensim")
    def setup(m):
        m.set_max_isometric_force(2500.0)
        m.set_optimal_fiber_length(0.087)
        m.set_tendon_slack_length(0.136)
        m.set_pennation_angle_at_optimal(0.0524)
        m.set_passive_fiber_strain_at_one_norm_force(0.5)
        m.set_default_activation(0.05)

    model, m = opensim_one_muscle(osim, "vastus", setup)
    path = tmp_path / "vastus.osim"
    model.printToXML(str(path))
    unit = from_osim(path, "vastus")
    got = [unit.muscle.F_max, unit.muscle.l_opt, unit.tendon.l_s, unit.muscle.alpha_opt,
           unit.muscle.e0, unit.muscle.a_0, unit.muscle.v_max, unit.tendon.eps0]
    want = [m.get_max_isometric_force(), m.get_optimal_fiber_length(),
            m.get_tendon_slack_length(), m.get_pennation_angle_at_optimal(),
            m.get_passive_fiber_strain_at_one_norm_force(), m.get_default_activation(),
            m.get_max_contraction_velocity(), m.get_tendon_strain_at_one_norm_force()]
    np.testing.assert_array_equal(got, want)


def test_old_home_still_works_and_names_the_new_one():
    import tendax.muscle

    with pytest.warns(DeprecationWarning, match="moved to tendax.mtu.from_osim"):
        assert tendax.muscle.from_osim is from_osim
    with pytest.warns(DeprecationWarning, match="tendax.mtu.OSIM_MUSCLES"):
        assert tendax.muscle.OSIM_MUSCLES is OSIM_MUSCLES
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        tendax.muscle.nope  # noqa: B018


THREE = OSIM.replace('<Millard2012AccelerationMuscle name="millard_acc">\n        '
                     '</Millard2012AccelerationMuscle>', """<Thelen2003Muscle name="vastus">
          <max_isometric_force>2500</max_isometric_force>
          <tendon_slack_length>0.2</tendon_slack_length>
        </Thelen2003Muscle>""").replace('name="rigid">\n          <ignore_tendon_compliance>'
                                         'true</ignore_tendon_compliance>', 'name="tibant">')


def test_every_muscle_of_a_model_as_one_batch(tmp_path):
    path = tmp_path / "three.osim"
    path.write_text(THREE)
    with pytest.raises(ValueError, match=r"2 classes \(2 DeGrooteFregly2016Muscle, 2 "
                                         r"Thelen2003Muscle\).*muscle_class="):
        from_osim(path)
    thelen = from_osim(path, muscle_class="Thelen2003Muscle")
    assert thelen.names == ("gastroc", "vastus") and thelen.muscle_class == "Thelen2003Muscle"
    np.testing.assert_array_equal(thelen.unit.muscle.F_max, [1500.0, 2500.0])
    for name in thelen.names:  # each member is what the one-muscle read gives
        one, member = from_osim(path, name), thelen.member(name)
        for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(member), strict=True):
            assert float(a) == float(b), name
    degroote = from_osim(path, muscle_class="DeGrooteFregly2016Muscle")
    assert degroote.names == ("soleus", "tibant") and degroote.index("tibant") == 1
    with pytest.raises(ValueError, match="no muscle 'nope' here; the muscles: soleus, tibant"):
        degroote.member("nope")
    with pytest.raises(ValueError, match="no Millard2012EquilibriumMuscle in the file"):
        from_osim(path, muscle_class="Millard2012EquilibriumMuscle")
