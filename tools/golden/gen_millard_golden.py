#!/usr/bin/env python3
"""Generate the golden fixture for OpenSim 4.6's Millard 2012 muscle curves (crates/model/src/millard.rs).

For each parameter set below it evaluates the three curves Millard2012EquilibriumMuscle uses,
ActiveForceLengthCurve, ForceVelocityCurve and FiberForceLengthCurve, with calcValue and
calcDerivative(x, 1) at 58 (passive), 60 (active) or 63 (velocity) points per curve: 5 points left
of the curve's domain (extrapolation, 0.5 to 1e-6 domain widths out), its two ends and points 1e-9
of the domain width inside them, 40 evenly spaced interior points, 4 seeded random interior points,
5 points right of the domain, and hand-placed points (1 and transition_norm_fiber_length for the
active curve; 0, +-0.5 and +-0.9 for the force-velocity curve). Domains:
[min_norm_active_fiber_length, max_norm_active_fiber_length] (active), [-1, 1] (velocity, v/vmax,
lengthening positive), [1 + strain_at_zero_force, 1 + strain_at_one_norm_force] (passive).

Parameter sets (`set` column):
  default          the curves' default constructors (OpenSim's default properties)
  rajagopal2016    muscle addbrev_r of <shared>/data/opensim/models/Rajagopal2016.osim; all 80
                   Millard2012EquilibriumMuscles of that model carry the same curve properties
                   (the script checks this), so one muscle stands for all of them
  rlu2023_gasmed_r, rlu2023_gaslat_r, rlu2023_recfem_r
                   muscles of RajagopalLaiUhlrich2023.osim (same directory), whose passive curves
                   have their own strains and set optional properties (their active and
                   velocity curves are Rajagopal 2016's)
  hand_a, hand_b   hand-picked non-default sets (every property changed; hand_b uses curviness
                   0 and 1 and leaves the passive optional properties unset, so OpenSim fills them)

Output: <repo>/tests/golden/golden_millard_curves.csv (< 120 KB). Lines starting with `#` carry the
parameters, one line per set and curve, as OpenSim reports them:

  #params,<set>,active,min_norm_active_fiber_length,transition_norm_fiber_length,
      max_norm_active_fiber_length,shallow_ascending_slope,minimum_value
  #params,<set>,velocity,concentric_slope_at_vmax,concentric_slope_near_vmax,isometric_slope,
      eccentric_slope_at_vmax,eccentric_slope_near_vmax,max_eccentric_velocity_force_multiplier,
      concentric_curviness,eccentric_curviness
  #params,<set>,passive,strain_at_zero_force,strain_at_one_norm_force,stiffness_at_low_force,
      stiffness_at_one_norm_force,curviness,stiffness_at_low_force_in_use,
      stiffness_at_one_norm_force_in_use,curviness_in_use

(the three optional passive properties are empty when the set leaves them unset; the *_in_use
values are what OpenSim built the curve with). Then the data, header

  set,curve,x,value,derivative

with curve `active` | `velocity` | `passive`, value = calcValue(x), derivative =
calcDerivative(x, 1). Numbers are written with %.17g.

Usage:  python3 tools/golden/gen_millard_golden.py [--out DIR] [--shared PATH]
"""
import argparse
import os

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SEED = 2012
N_INTERIOR = 40
N_RANDOM = 4
OUTSIDE = [0.5, 0.25, 0.1, 0.02, 1e-6]  # distances outside the domain, in domain widths
INSIDE = 1e-9
# Hand-picked sets: (active args, velocity args, passive (e0, e1, optional triple or None)).
HAND = {
    "hand_a": ((0.5, 0.8, 1.6, 0.5, 0.05),
               (0.1, 0.3, 4.0, 0.05, 0.2, 1.8, 0.3, 0.5),
               (0.05, 0.6, (0.1, 4.0, 0.3))),
    "hand_b": ((0.35, 0.6, 2.1, 0.0, 0.0),
               (0.0, 1.0, 8.0, 0.0, 0.05, 1.25, 0.0, 1.0),
               (-0.1, 0.5, None)),
}
RLU_MUSCLES = ["gasmed_r", "gaslat_r", "recfem_r"]


def g(x):
    return "%.17g" % x


def active_params(c):
    return [c.getMinActiveFiberLength(), c.getTransitionFiberLength(), c.getMaxActiveFiberLength(),
            c.getShallowAscendingSlope(), c.getMinValue()]


def velocity_params(c):
    return [c.getConcentricSlopeAtVmax(), c.getConcentricSlopeNearVmax(), c.getIsometricSlope(),
            c.getEccentricSlopeAtVmax(), c.getEccentricSlopeNearVmax(),
            c.getMaxEccentricVelocityForceMultiplier(), c.getConcentricCurviness(),
            c.getEccentricCurviness()]


def passive_params(c):
    """Strains, the optional properties as set (None when empty), and the values in use."""
    if c.getPropertyByName("stiffness_at_low_force").size() > 0:
        opt = [c.get_stiffness_at_low_force(), c.get_stiffness_at_one_norm_force(), c.get_curviness()]
    else:
        opt = [None, None, None]
    in_use = [c.getStiffnessAtLowForceInUse(), c.getStiffnessAtOneNormForceInUse(), c.getCurvinessInUse()]
    return [c.getStrainAtZeroForce(), c.getStrainAtOneNormForce()] + opt + in_use


def sample(a, b, extra, rng):
    w = b - a
    xs = [a - d * w for d in OUTSIDE] + [a, a + INSIDE * w]
    xs += list(np.linspace(a, b, N_INTERIOR + 2)[1:-1])
    xs += [x for x in extra if a < x < b]
    xs += list(rng.uniform(a, b, N_RANDOM))
    xs += [b - INSIDE * w, b] + [b + d * w for d in reversed(OUTSIDE)]
    return sorted(float(x) for x in xs)


def curves_of_muscle(model, name):
    mus = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(name))
    return mus.getActiveForceLengthCurve(), mus.getForceVelocityCurve(), mus.getFiberForceLengthCurve()


def key_of(curves):
    a, v, p = curves
    return tuple(active_params(a) + velocity_params(v) + passive_params(p))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"),
                    help="output directory (default: <repo>/tests/golden)")
    ap.add_argument("--shared", default=os.path.join(os.path.dirname(REPO), "shared"),
                    help="directory containing data/opensim (default: <repo>/../shared)")
    args = ap.parse_args()
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    print("OpenSim %s" % osim.__version__)
    models = os.path.join(args.shared, "data", "opensim", "models")

    sets = [("default", (osim.ActiveForceLengthCurve(), osim.ForceVelocityCurve(),
                         osim.FiberForceLengthCurve()))]

    raj = osim.Model(os.path.join(models, "Rajagopal2016.osim"))
    keys = set()
    n_millard = 0
    for i in range(raj.getMuscles().getSize()):
        name = raj.getMuscles().get(i).getName()
        if osim.Millard2012EquilibriumMuscle.safeDownCast(raj.getMuscles().get(i)) is None:
            continue
        n_millard += 1
        keys.add(key_of(curves_of_muscle(raj, name)))
    assert len(keys) == 1, "Rajagopal2016's Millard muscles no longer share one curve set"
    print("  Rajagopal2016: %d Millard2012EquilibriumMuscles, one curve parameter set" % n_millard)
    sets.append(("rajagopal2016", curves_of_muscle(raj, "addbrev_r")))

    rlu = osim.Model(os.path.join(models, "RajagopalLaiUhlrich2023.osim"))
    for name in RLU_MUSCLES:
        sets.append(("rlu2023_" + name, curves_of_muscle(rlu, name)))

    for name, (a, v, (e0, e1, opt)) in HAND.items():
        if opt is None:
            p = osim.FiberForceLengthCurve()
            p.setCurveStrains(e0, e1)
        else:
            p = osim.FiberForceLengthCurve(e0, e1, opt[0], opt[1], opt[2])
        sets.append((name, (osim.ActiveForceLengthCurve(*a), osim.ForceVelocityCurve(*v), p)))

    rng = np.random.default_rng(SEED)
    lines = []
    rows = []
    for name, (a, v, p) in sets:
        pa, pv, pp = active_params(a), velocity_params(v), passive_params(p)
        lines.append(",".join(["#params", name, "active"] + [g(x) for x in pa]))
        lines.append(",".join(["#params", name, "velocity"] + [g(x) for x in pv]))
        lines.append(",".join(["#params", name, "passive"] + ["" if x is None else g(x) for x in pp]))
        domains = [
            ("active", a, pa[0], pa[2], [1.0, pa[1]]),
            ("velocity", v, -1.0, 1.0, [0.0, -0.9, 0.9, -0.5, 0.5]),
            ("passive", p, 1.0 + pp[0], 1.0 + pp[1], []),
        ]
        for curve, fn, lo, hi, extra in domains:
            for x in sample(lo, hi, extra, rng):
                rows.append([name, curve, g(x), g(fn.calcValue(x)), g(fn.calcDerivative(x, 1))])
        print("  %-18s passive in use: k_low %s, k_iso %s, curviness %s" % (name, g(pp[5]), g(pp[6]), g(pp[7])))

    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "golden_millard_curves.csv")
    with open(path, "w", newline="\n") as fh:
        for line in lines:
            fh.write(line + "\n")
        fh.write("set,curve,x,value,derivative\n")
        for r in rows:
            fh.write(",".join(r) + "\n")
    print("  wrote %-45s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows), os.path.getsize(path)))


if __name__ == "__main__":
    main()
