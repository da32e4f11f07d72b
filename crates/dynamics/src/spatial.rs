//! Spatial (6-D) motion and force vectors in Plücker coordinates at the ground origin,
//! expressed in ground axes (Featherstone's notation; Pinocchio's world-frame algorithms).
//!
//! A motion `(w, v)`: angular velocity `w` and the velocity `v` of the body-fixed point that
//! is momentarily at the origin; the velocity of a point `p` is `v + w × p`.
//! A force `(n, f)`: force `f` and its moment `n` about the origin.

use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use nalgebra::{Matrix3, Vector3};

/// A spatial motion vector (twist or spatial acceleration).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Motion {
    /// Angular part \[rad/s or rad/s²\].
    pub w: Vector3<f64>,
    /// Linear part at the origin \[m/s or m/s²\].
    pub v: Vector3<f64>,
}

/// A spatial force vector (wrench).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Force {
    /// Moment about the origin \[N·m\].
    pub n: Vector3<f64>,
    /// Force \[N\].
    pub f: Vector3<f64>,
}

impl Motion {
    /// Zero motion.
    pub const ZERO: Motion = Motion { w: Vector3::new(0.0, 0.0, 0.0), v: Vector3::new(0.0, 0.0, 0.0) };

    /// From parts.
    #[inline]
    #[must_use]
    pub fn new(w: Vector3<f64>, v: Vector3<f64>) -> Self {
        Self { w, v }
    }

    /// Motion cross product `self ×m other`.
    #[inline]
    #[must_use]
    pub fn cross_motion(&self, o: &Motion) -> Motion {
        Motion { w: self.w.cross(&o.w), v: self.w.cross(&o.v) + self.v.cross(&o.w) }
    }

    /// Force cross product `self ×* f`.
    #[inline]
    #[must_use]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force { n: self.w.cross(&f.n) + self.v.cross(&f.f), f: self.w.cross(&f.f) }
    }

    /// Power pairing `self · f` \[W for a twist\].
    #[inline]
    #[must_use]
    pub fn dot(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }

    /// Linear velocity (or acceleration in the spatial sense) of the point `p`.
    #[inline]
    #[must_use]
    pub fn at_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.v + self.w.cross(p)
    }
}

impl Force {
    /// Zero force.
    pub const ZERO: Force = Force { n: Vector3::new(0.0, 0.0, 0.0), f: Vector3::new(0.0, 0.0, 0.0) };

    /// A force `f` applied at the point `p` plus a free moment `torque` (all in ground).
    #[inline]
    #[must_use]
    pub fn at_point(f: &Vector3<f64>, p: &Vector3<f64>, torque: &Vector3<f64>) -> Self {
        Self { n: p.cross(f) + torque, f: *f }
    }

    /// Moment about the point `p`.
    #[inline]
    #[must_use]
    pub fn moment_about(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.n - p.cross(&self.f)
    }
}

macro_rules! linear_ops {
    ($t:ident, $a:ident, $b:ident) => {
        impl Add for $t {
            type Output = $t;
            #[inline]
            fn add(self, o: $t) -> $t {
                $t { $a: self.$a + o.$a, $b: self.$b + o.$b }
            }
        }
        impl Sub for $t {
            type Output = $t;
            #[inline]
            fn sub(self, o: $t) -> $t {
                $t { $a: self.$a - o.$a, $b: self.$b - o.$b }
            }
        }
        impl AddAssign for $t {
            #[inline]
            fn add_assign(&mut self, o: $t) {
                self.$a += o.$a;
                self.$b += o.$b;
            }
        }
        impl SubAssign for $t {
            #[inline]
            fn sub_assign(&mut self, o: $t) {
                self.$a -= o.$a;
                self.$b -= o.$b;
            }
        }
        impl Mul<f64> for $t {
            type Output = $t;
            #[inline]
            fn mul(self, s: f64) -> $t {
                $t { $a: self.$a * s, $b: self.$b * s }
            }
        }
        impl Neg for $t {
            type Output = $t;
            #[inline]
            fn neg(self) -> $t {
                $t { $a: -self.$a, $b: -self.$b }
            }
        }
    };
}
linear_ops!(Motion, w, v);
linear_ops!(Force, n, f);

/// A rigid body's spatial inertia in ground, stored by its parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass \[kg\].
    pub mass: f64,
    /// Centre of mass in ground \[m\].
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, ground axes \[kg·m²\].
    pub inertia_com: Matrix3<f64>,
}

impl Inertia {
    /// `I · V`: the spatial momentum of a body moving with twist `V`.
    #[inline]
    #[must_use]
    pub fn apply(&self, m: &Motion) -> Force {
        let lin = (m.v + m.w.cross(&self.com)) * self.mass;
        Force { n: self.inertia_com * m.w + self.com.cross(&lin), f: lin }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_products_are_dual() {
        // (v ×m m) · f = −m · (v ×* f)
        let v = Motion::new(Vector3::new(0.1, -0.3, 0.7), Vector3::new(1.0, 2.0, -0.5));
        let m = Motion::new(Vector3::new(-0.4, 0.2, 0.9), Vector3::new(0.3, -1.1, 0.2));
        let f = Force { n: Vector3::new(0.5, 0.1, -0.2), f: Vector3::new(-1.0, 0.4, 2.0) };
        assert!((v.cross_motion(&m).dot(&f) + m.dot(&v.cross_force(&f))).abs() < 1e-14);
    }

    #[test]
    fn inertia_gives_kinetic_energy() {
        let i = Inertia {
            mass: 2.0,
            com: Vector3::new(0.3, -0.2, 0.1),
            inertia_com: Matrix3::from_diagonal(&Vector3::new(0.1, 0.2, 0.3)),
        };
        let m = Motion::new(Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, 0.0, 0.0));
        // Pure rotation about z through the origin: 2 KE = I_zz + m (x² + y²).
        let two_ke = m.dot(&i.apply(&m));
        assert!((two_ke - (0.3 + 2.0 * (0.09 + 0.04))).abs() < 1e-14);
    }
}
