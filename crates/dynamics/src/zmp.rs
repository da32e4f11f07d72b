//! Zero moment point, support polygon and the paper's balance term `τ₊`.
//!
//! The ground is the plane `y = 0`. The root wrench `W = (n, f)` (at the ground origin) is what
//! the environment must supply to produce the motion (from [`Data::root_wrench`](crate::Data::root_wrench)).
//! The zero moment point is the point `p` of the ground about which `W` has no horizontal
//! moment: `p_x = n_z / f_y`, `p_z = −n_x / f_y`. This holds for any gravity direction: only
//! the wrench enters, and the ground stays level.
//!
//! If the feet push (`f_y > 0`) and the ZMP lies in the support polygon (the convex hull of the
//! touching contact points), the ground can supply `W` and `τ₊ = 0`. Otherwise `τ₊` is the
//! smallest moment the feet would have to add: moving the normal force from the ZMP to the
//! nearest polygon point `c`, `τ₊ = (c − p) × (0, f_y, 0)`, of size `f_y · dist(p, polygon)`.
//! With no contact, or a normal force that would have to pull the body down (`f_y ≤ 0`), the
//! whole root wrench is unsupported.

use nalgebra::{Vector2, Vector3};

use crate::spatial::Force;

/// The zero moment point of a wrench on the ground plane, `None` when `f_y ≤ 0`.
#[must_use]
pub fn zmp(wrench: &Force) -> Option<Vector3<f64>> {
    (wrench.f.y > 0.0).then(|| Vector3::new(wrench.n.z / wrench.f.y, 0.0, -wrench.n.x / wrench.f.y))
}

/// A convex polygon on the ground, vertices `(x, z)` counter-clockwise seen from above
/// (looking down −y), built by [`SupportPolygon::hull_mut`] without allocating once warm.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SupportPolygon {
    /// Hull vertices `(x, z)` \[m\]; 0 (no contact), 1 (a point), 2 (a segment) or more.
    pub vertices: Vec<Vector2<f64>>,
    scratch: Vec<Vector2<f64>>,
}

fn cross2(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Nearest point of the segment `[a, b]` to `p`, and its parameter `t ∈ [0, 1]`.
fn nearest_on_segment(a: &Vector2<f64>, b: &Vector2<f64>, p: &Vector2<f64>) -> (Vector2<f64>, f64) {
    let d = b - a;
    let len2 = d.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&d) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (a + d * t, t)
}

/// Where the nearest polygon point lies: on vertex `i`, or on edge `(i, j)` at parameter `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NearestFeature {
    /// The point is inside the polygon.
    Inside,
    /// The nearest point is on the edge from vertex `i` to vertex `j` at parameter `t`.
    Edge {
        /// First vertex.
        i: usize,
        /// Second vertex.
        j: usize,
        /// Parameter along the edge.
        t: f64,
    },
}

impl SupportPolygon {
    /// Replaces the polygon by the convex hull of the ground projections `(x, z)` of `points`
    /// (Andrew's monotone chain). Collinear points are dropped.
    pub fn hull_mut(&mut self, points: impl Iterator<Item = Vector3<f64>>) {
        self.scratch.clear();
        self.scratch.extend(points.map(|p| Vector2::new(p.x, p.z)));
        self.scratch.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        self.scratch.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
        self.vertices.clear();
        let n = self.scratch.len();
        if n <= 2 {
            self.vertices.extend_from_slice(&self.scratch);
            return;
        }
        // Lower hull, then upper hull.
        for i in 0..n {
            let p = self.scratch[i];
            while self.vertices.len() >= 2
                && cross2(&self.vertices[self.vertices.len() - 2], &self.vertices[self.vertices.len() - 1], &p) <= 0.0
            {
                self.vertices.pop();
            }
            self.vertices.push(p);
        }
        let lower = self.vertices.len() + 1;
        for i in (0..n - 1).rev() {
            let p = self.scratch[i];
            while self.vertices.len() >= lower
                && cross2(&self.vertices[self.vertices.len() - 2], &self.vertices[self.vertices.len() - 1], &p) <= 0.0
            {
                self.vertices.pop();
            }
            self.vertices.push(p);
        }
        self.vertices.pop();
    }

    /// Nearest point of the polygon to `p` (`(x, z)`) and where it lies; `p` itself when
    /// inside. `None` for an empty polygon.
    #[must_use]
    pub fn nearest(&self, p: &Vector2<f64>) -> Option<(Vector2<f64>, NearestFeature)> {
        let v = &self.vertices;
        match v.len() {
            0 => None,
            1 => Some((v[0], NearestFeature::Edge { i: 0, j: 0, t: 0.0 })),
            2 => {
                let (c, t) = nearest_on_segment(&v[0], &v[1], p);
                Some((c, NearestFeature::Edge { i: 0, j: 1, t }))
            }
            n => {
                let inside = (0..n).all(|i| cross2(&v[i], &v[(i + 1) % n], p) >= 0.0);
                if inside {
                    return Some((*p, NearestFeature::Inside));
                }
                let mut best = (f64::INFINITY, *p, NearestFeature::Inside);
                for i in 0..n {
                    let j = (i + 1) % n;
                    let (c, t) = nearest_on_segment(&v[i], &v[j], p);
                    let d = (c - p).norm_squared();
                    if d < best.0 {
                        best = (d, c, NearestFeature::Edge { i, j, t });
                    }
                }
                Some((best.1, best.2))
            }
        }
    }
}

/// The balance of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Balance {
    /// Zero moment point on the ground \[m\] (`None` when `f_y ≤ 0`).
    pub zmp: Option<Vector3<f64>>,
    /// Whether the ground can supply the root wrench (ZMP inside a non-empty polygon, `f_y > 0`).
    pub supported: bool,
    /// The paper's `τ₊` \[N·m\]: zero when supported; `(c − p) × (0, f_y, 0)` when the ZMP is
    /// outside; when unsupported entirely, the root wrench's moment about the ZMP (or about the
    /// origin when there is no ZMP).
    pub tau_plus: Vector3<f64>,
    /// The part of the root wrench nobody can supply: zero when the feet can, the whole wrench
    /// with no contact or `f_y ≤ 0`, and the moment `τ₊` alone otherwise.
    pub unsupported: Force,
    /// Distance from the ZMP to the polygon \[m\] (0 inside).
    pub distance: f64,
}

/// The balance term of one frame for the root wrench and the support polygon.
#[must_use]
pub fn balance(wrench: &Force, polygon: &SupportPolygon) -> Balance {
    let zmp = zmp(wrench);
    let whole = |zmp: Option<Vector3<f64>>| Balance {
        zmp,
        supported: false,
        tau_plus: zmp.map_or(wrench.n, |p| wrench.moment_about(&p)),
        unsupported: *wrench,
        distance: f64::INFINITY,
    };
    let Some(p) = zmp else { return whole(None) };
    let p2 = Vector2::new(p.x, p.z);
    let Some((c, feature)) = polygon.nearest(&p2) else { return whole(zmp) };
    if feature == NearestFeature::Inside {
        return Balance { zmp, supported: true, tau_plus: Vector3::zeros(), unsupported: Force::ZERO, distance: 0.0 };
    }
    let arm = Vector3::new(c.x - p.x, 0.0, c.y - p.z);
    let tau_plus = arm.cross(&Vector3::new(0.0, wrench.f.y, 0.0));
    Balance {
        zmp,
        supported: false,
        tau_plus,
        unsupported: Force { n: tau_plus, f: Vector3::zeros() },
        distance: arm.norm(),
    }
}

/// The smooth balance cost `s = f_y² · dist(p, polygon)²` (the squared size of `τ₊`) and its
/// gradient with respect to the root wrench `(n, f)`; the nearest polygon point is held fixed
/// (its own motion enters through [`smooth_balance_polygon_gradient`]). Zero inside. With no
/// ZMP or no polygon the cost is `‖W‖²` (the whole wrench), gradient `2W`.
#[must_use]
pub fn smooth_balance(wrench: &Force, polygon: &SupportPolygon) -> (f64, Force) {
    let whole = (wrench.n.norm_squared() + wrench.f.norm_squared(), *wrench * 2.0);
    let Some(p) = zmp(wrench) else { return whole };
    let Some((c, feature)) = polygon.nearest(&Vector2::new(p.x, p.z)) else { return whole };
    if feature == NearestFeature::Inside {
        return (0.0, Force::ZERO);
    }
    let fy = wrench.f.y;
    let (dx, dz) = (p.x - c.x, p.z - c.y);
    let d2 = dx * dx + dz * dz;
    let cost = fy * fy * d2;
    // ∂cost/∂p = 2 f_y² (p − c); p_x = n_z/f_y, p_z = −n_x/f_y.
    let (gx, gz) = (2.0 * fy * fy * dx, 2.0 * fy * fy * dz);
    let mut grad = Force::ZERO;
    grad.n.z = gx / fy;
    grad.n.x = -gz / fy;
    grad.f.y = 2.0 * fy * d2 + gx * (-wrench.n.z / (fy * fy)) + gz * (wrench.n.x / (fy * fy));
    (cost, grad)
}

/// Gradient of [`smooth_balance`]'s cost with respect to the polygon's vertices `(x, z)`
/// (the touching contact points move with the feet): returns `(vertex index, gradient)` for
/// the one or two vertices of the nearest feature, or nothing inside.
#[must_use]
pub fn smooth_balance_polygon_gradient(wrench: &Force, polygon: &SupportPolygon) -> [(usize, Vector2<f64>); 2] {
    let none = [(0, Vector2::zeros()), (0, Vector2::zeros())];
    let Some(p) = zmp(wrench) else { return none };
    let p2 = Vector2::new(p.x, p.z);
    match polygon.nearest(&p2) {
        Some((c, NearestFeature::Edge { i, j, t })) => {
            let g = (p2 - c) * (-2.0 * wrench.f.y * wrench.f.y);
            [(i, g * (1.0 - t)), (j, g * t)]
        }
        _ => none,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> SupportPolygon {
        let mut s = SupportPolygon::default();
        s.hull_mut(
            [(0.0, 0.0), (0.2, 0.0), (0.2, 0.1), (0.0, 0.1), (0.1, 0.05)]
                .into_iter()
                .map(|(x, z)| Vector3::new(x, 0.0, z)),
        );
        s
    }

    fn wrench_with_zmp(x: f64, z: f64, fy: f64) -> Force {
        // A pure normal force at (x, 0, z).
        Force::at_point(&Vector3::new(0.0, fy, 0.0), &Vector3::new(x, 0.0, z), &Vector3::zeros())
    }

    #[test]
    fn hull_drops_interior_points() {
        assert_eq!(square().vertices.len(), 4);
    }

    #[test]
    fn zmp_of_a_normal_force_is_its_point() {
        let p = zmp(&wrench_with_zmp(0.3, -0.2, 700.0)).unwrap();
        assert!((p - Vector3::new(0.3, 0.0, -0.2)).norm() < 1e-15);
        assert!(zmp(&wrench_with_zmp(0.3, -0.2, -10.0)).is_none());
    }

    #[test]
    fn tau_plus_is_zero_inside_and_grows_linearly_outside() {
        let poly = square();
        let b = balance(&wrench_with_zmp(0.1, 0.05, 700.0), &poly);
        assert!(b.supported && b.tau_plus == Vector3::zeros());
        for d in [0.01, 0.02, 0.05] {
            let b = balance(&wrench_with_zmp(0.2 + d, 0.05, 700.0), &poly);
            assert!(!b.supported);
            assert!((b.tau_plus.norm() - 700.0 * d).abs() < 1e-10, "{d}");
            assert!((b.distance - d).abs() < 1e-14);
        }
        // No contact: the whole wrench is unsupported.
        let w = wrench_with_zmp(0.1, 0.05, 700.0);
        assert_eq!(balance(&w, &SupportPolygon::default()).unsupported, w);
    }

    #[test]
    fn smooth_gradient_matches_finite_differences() {
        let poly = square();
        let w = Force { n: Vector3::new(-30.0, 4.0, 190.0), f: Vector3::new(20.0, 650.0, -15.0) };
        let (_, g) = smooth_balance(&w, &poly);
        let h = 1e-5;
        let mut fd = [0.0; 6];
        for k in 0..6 {
            let bump = |s: f64| {
                let mut x = w;
                if k < 3 {
                    x.n[k] += s
                } else {
                    x.f[k - 3] += s
                }
                smooth_balance(&x, &poly).0
            };
            fd[k] = (bump(h) - bump(-h)) / (2.0 * h);
        }
        let ga = [g.n.x, g.n.y, g.n.z, g.f.x, g.f.y, g.f.z];
        for k in 0..6 {
            assert!((ga[k] - fd[k]).abs() < 1e-5 * (1.0 + fd[k].abs()), "{k}: {} vs {}", ga[k], fd[k]);
        }
    }
}
