"""`from_osim`: a muscle of an OpenSim model file as a muscle-tendon unit (plain XML).

OpenSim writes only the properties that differ from their defaults, so a property
missing from the file takes OpenSim's default, which is the tendax default of the
matching field (`DeGrooteParams`, `ThelenParams`, `MillardParams`,
`tendax.mtu.DeGrooteTendon`, `tendax.mtu.ThelenTendon`, `tendax.mtu.MillardTendon`).
A property of a curve sub-object (Millard's `ActiveForceLengthCurve`, ...) is named
by its path, `Curve/property`. opensim itself is not needed.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import equinox as eqx
import jax
import jax.numpy as jnp

from ._contraction import MuscleTendonUnit

#: OpenSim muscle classes tendax has, and how each OpenSim property maps to a field.
OSIM_MUSCLES = {
    "DeGrooteFregly2016Muscle": {
        "muscle": {
            "max_isometric_force": "F_max",
            "optimal_fiber_length": "l_opt",
            "pennation_angle_at_optimal": "alpha_opt",
            "max_contraction_velocity": "v_max",
            "activation_time_constant": "tau_a",
            "deactivation_time_constant": "tau_d",
            "activation_dynamics_smoothing": "b",
            "default_activation": "a_0",
            "passive_fiber_strain_at_one_norm_force": "e0",
            "active_force_width_scale": "width_scale",
            "fiber_damping": "beta",
        },
        "tendon": {
            "tendon_slack_length": "l_s",
            "tendon_strain_at_one_norm_force": "eps0",
        },
    },
    "Thelen2003Muscle": {
        "muscle": {
            "max_isometric_force": "F_max",
            "optimal_fiber_length": "l_opt",
            "pennation_angle_at_optimal": "alpha_opt",
            "max_contraction_velocity": "v_max",
            "FmaxMuscleStrain": "e0",
            "KshapePassive": "k_pe",
            "KshapeActive": "gamma",
            "Af": "A_f",
            "Flen": "F_len",
            "fv_linear_extrap_threshold": "fv_threshold",
            "maximum_pennation_angle": "alpha_max",
            "activation_time_constant": "tau_a",
            "deactivation_time_constant": "tau_d",
            "minimum_activation": "a_min",
            "default_activation": "a_0",
        },
        "tendon": {
            "tendon_slack_length": "l_s",
            "FmaxTendonStrain": "eps0",
        },
    },
    "Millard2012EquilibriumMuscle": {
        "muscle": {
            "max_isometric_force": "F_max",
            "optimal_fiber_length": "l_opt",
            "pennation_angle_at_optimal": "alpha_opt",
            "max_contraction_velocity": "v_max",
            "fiber_damping": "beta",
            "maximum_pennation_angle": "alpha_max",
            "activation_time_constant": "tau_a",
            "deactivation_time_constant": "tau_d",
            "minimum_activation": "a_min",
            "default_activation": "a_0",
            "ActiveForceLengthCurve/min_norm_active_fiber_length": "fal_min_length",
            "ActiveForceLengthCurve/transition_norm_fiber_length": "fal_transition_length",
            "ActiveForceLengthCurve/max_norm_active_fiber_length": "fal_max_length",
            "ActiveForceLengthCurve/shallow_ascending_slope": "fal_shallow_slope",
            "ActiveForceLengthCurve/minimum_value": "fal_min_value",
            "ForceVelocityCurve/concentric_slope_at_vmax": "fv_con_slope_at_vmax",
            "ForceVelocityCurve/concentric_slope_near_vmax": "fv_con_slope_near_vmax",
            "ForceVelocityCurve/isometric_slope": "fv_iso_slope",
            "ForceVelocityCurve/eccentric_slope_at_vmax": "fv_ecc_slope_at_vmax",
            "ForceVelocityCurve/eccentric_slope_near_vmax": "fv_ecc_slope_near_vmax",
            "ForceVelocityCurve/max_eccentric_velocity_force_multiplier": "fv_ecc_force_max",
            "ForceVelocityCurve/concentric_curviness": "fv_con_curviness",
            "ForceVelocityCurve/eccentric_curviness": "fv_ecc_curviness",
            "FiberForceLengthCurve/strain_at_zero_force": "fpe_strain_at_zero",
            "FiberForceLengthCurve/strain_at_one_norm_force": "fpe_strain_at_one",
            "FiberForceLengthCurve/stiffness_at_low_force": "fpe_stiffness_low",
            "FiberForceLengthCurve/stiffness_at_one_norm_force": "fpe_stiffness_one",
            "FiberForceLengthCurve/curviness": "fpe_curviness",
        },
        "tendon": {
            "tendon_slack_length": "l_s",
            "TendonForceLengthCurve/strain_at_one_norm_force": "eps0",
            "TendonForceLengthCurve/stiffness_at_one_norm_force": "k_one",
            "TendonForceLengthCurve/norm_force_at_toe_end": "f_toe",
            "TendonForceLengthCurve/curviness": "curviness",
        },
    },
}


def _classes(kind):
    """`(muscle params class, tendon law class)` of OpenSim muscle class `kind`."""
    from ..muscle import DeGrooteParams, MillardParams, ThelenParams
    from ._tendons import DeGrooteTendon, MillardTendon, ThelenTendon

    return {"DeGrooteFregly2016Muscle": (DeGrooteParams, DeGrooteTendon),
            "Thelen2003Muscle": (ThelenParams, ThelenTendon),
            "Millard2012EquilibriumMuscle": (MillardParams, MillardTendon)}[kind]

#: Boolean properties whose `true` value selects a variant tendax does not have.
_UNSUPPORTED_FLAGS = ("ignore_tendon_compliance", "ignore_activation_dynamics",
                      "ignore_passive_fiber_force")

#: Muscle classes of OpenSim 4.6 (to tell an unsupported muscle from another element).
_OSIM_MUSCLE_CLASSES = (
    "DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle", "Millard2012AccelerationMuscle",
    "Thelen2003Muscle", "RigidTendonMuscle", "McKibbenActuator", "Schutte1993Muscle_Deprecated",
    "Delp1990Muscle_Deprecated", "Thelen2003Muscle_Deprecated", "ContDerivMuscle_Deprecated",
    "MeyerFregly2016Muscle",
)


def _muscles(root):
    """`{name: element}` of every muscle-like element (a `*Muscle*` tag with a name)."""
    found = {}
    for el in root.iter():
        tag = el.tag.split("}")[-1]
        if (tag in _OSIM_MUSCLE_CLASSES or tag.endswith("Muscle")) and "name" in el.attrib:
            found[el.attrib["name"]] = el
    return found


def _number(el, prop, path, name):
    text = (el.text or "").strip()
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{path}: muscle {name!r}: property <{prop}> is not a number: "
                         f"{text!r}.") from None


class OsimMuscles(eqx.Module):
    """Every muscle of an OpenSim model (of one class) as one batched unit, by name.

    `unit`'s fields carry one entry per muscle along their leading axis, in `names`
    order, so `simulate_contraction(muscles.unit, path)` runs them all in one batched
    solve (a path with a batched length gives each its own); `member(name)` is one of
    them, as `from_osim(path, name)` reads it.
    """

    unit: MuscleTendonUnit
    """The muscles and their tendons, batched along the muscle axis."""
    names: tuple = eqx.field(static=True)
    """Muscle names, in file order (the labels of the batch axis)."""
    muscle_class: str = eqx.field(static=True)
    """The OpenSim class of every muscle here."""

    def index(self, name: str) -> int:
        """Position of muscle `name` on the batch axis. **Raises:** `ValueError` naming
        the muscles there are."""
        if name not in self.names:
            raise ValueError(f"no muscle {name!r} here; the muscles: {', '.join(self.names)}.")
        return self.names.index(name)

    def member(self, name: str) -> MuscleTendonUnit:
        """The unbatched unit of muscle `name`."""
        k = self.index(name)
        # a field shared by every muscle (a scalar, e.g. a swapped-in tendon's
        # microstructure) is kept as it is
        return jax.tree.map(lambda x: x[k] if jnp.ndim(x) else x, self.unit)


def _parse(path):
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file.")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ValueError(f"{path}: not an XML (.osim) file: {err}.") from None
    return path, _muscles(root)


def from_osim(path, name: str | None = None, *, muscle_class: str | None = None):
    """Read a muscle (or every muscle) of an OpenSim model file as tendax parameters.

    Supported: `DeGrooteFregly2016Muscle` -> `DeGrooteParams` (muscle) and
    `tendax.mtu.DeGrooteTendon` (its tendon); `Thelen2003Muscle` -> `ThelenParams` and
    `tendax.mtu.ThelenTendon`; `Millard2012EquilibriumMuscle` -> `MillardParams` and
    `tendax.mtu.MillardTendon`, its curve sub-objects included (property names in
    `OSIM_MUSCLES`); properties absent from the file take OpenSim's defaults
    (tendax's). Swap the tendon with `unit.with_tendon(...)`, e.g. for the [M12]
    collagen tendon.

    **Arguments:**

    - `path`: the `.osim` file.
    - `name`: the muscle's `name` attribute; None: every muscle of the file.
    - `muscle_class`: with `name=None`, only the muscles of this OpenSim class (needed
      when the file mixes classes, whose parameters cannot share one batch).

    **Returns:** a `MuscleTendonUnit` for a `name`; else an `OsimMuscles` (the batched
    unit and the muscle names).

    **Raises:** `ValueError` for a missing or unreadable file, an unknown muscle name
    (listing the muscles in the file), a muscle class tendax does not have (listing
    those it has), a file of several classes without `muscle_class` (naming them and
    their counts), a non-numeric property, or a variant tendax does not model
    (`ignore_tendon_compliance`, `ignore_activation_dynamics`,
    `ignore_passive_fiber_force` set to true).
    """
    path, muscles = _parse(path)
    if name is not None:
        if name not in muscles:
            listed = ", ".join(f"{n} ({el.tag})" for n, el in muscles.items()) or "none"
            raise ValueError(f"{path}: no muscle named {name!r}; the file has: {listed}.")
        return _unit(path, name, muscles[name])
    kinds = {}
    for n, el in muscles.items():
        kinds.setdefault(el.tag.split("}")[-1], []).append(n)
    if muscle_class is not None:
        if muscle_class not in kinds:
            raise ValueError(f"{path}: no {muscle_class} in the file; it has: "
                             + ", ".join(f"{len(v)} {k}" for k, v in kinds.items()) + ".")
        kinds = {muscle_class: kinds[muscle_class]}
    if not kinds:
        raise ValueError(f"{path}: the file has no muscles.")
    if len(kinds) > 1:
        raise ValueError(f"{path}: the muscles are of {len(kinds)} classes ("
                         + ", ".join(f"{len(v)} {k}" for k, v in kinds.items())
                         + "), which cannot share one batch; pass muscle_class= to read "
                         "one class at a time.")
    (kind, names), = kinds.items()
    units = [_unit(path, n, muscles[n]) for n in names]
    try:
        batched = jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, float) for x in xs]),
                               *units)
    except ValueError as err:
        raise ValueError(f"{path}: the {kind} muscles differ in which optional properties "
                         f"they set, so they cannot share one batch ({err}); read them one "
                         "by one with from_osim(path, name).") from None
    return OsimMuscles(unit=batched, names=tuple(names), muscle_class=kind)


def _unit(path, name, el):
    """The `MuscleTendonUnit` of the muscle element `el` named `name`."""
    kind = el.tag.split("}")[-1]
    if kind not in OSIM_MUSCLES:
        raise ValueError(
            f"{path}: muscle {name!r} is a {kind}, which tendax does not have; tendax reads "
            + ", ".join(OSIM_MUSCLES) + " (and models the [M12] Hill muscle, "
            "tendax.MuscleParams). Replace the muscle in OpenSim or build its tendax params "
            "by hand."
        )
    for flag in _UNSUPPORTED_FLAGS:
        child = el.find(flag)
        if child is not None and (child.text or "").strip().lower() == "true":
            raise ValueError(f"{path}: muscle {name!r} sets {flag} = true, a variant tendax "
                             "does not model (it has an elastic tendon, activation dynamics "
                             "and the passive fiber force); set it to false.")
    mode = el.find("tendon_compliance_dynamics_mode")
    if mode is not None and (mode.text or "").strip() not in ("explicit", "implicit"):
        raise ValueError(f"{path}: muscle {name!r}: unknown tendon_compliance_dynamics_mode "
                         f"{mode.text!r}.")
    values = {}
    for part, table in OSIM_MUSCLES[kind].items():
        values[part] = {}
        for prop, field in table.items():
            child = el.find(prop)
            if child is not None:
                values[part][field] = _number(child, prop, path, name)
    muscle_cls, tendon_cls = _classes(kind)
    return MuscleTendonUnit(muscle_cls(**values["muscle"]), tendon_cls(**values["tendon"]))
