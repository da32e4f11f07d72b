//! Exact derivatives of inverse dynamics, `∂τ/∂q`, `∂τ/∂v` and `∂τ/∂a = M(q)`, over OpenSim
//! custom joints, with gravity in any direction, point loads and elastic bands.
//!
//! # Approach
//!
//! The analytic world-frame RNEA derivatives of Carpentier & Mansard ("Analytical derivatives
//! of rigid body dynamics algorithms", RSS 2018; Pinocchio's `computeRNEADerivatives`) hold for
//! joints whose local motion subspace is constant. A custom joint is not one, but it is a chain
//! of up to six such *elementary* joints with massless links in between: the driven
//! translations along the fixed axes of `F`, then the driven rotations about `u1, u2, u3`
//! through the origin of `M`. Each elementary value is a function of one coordinate,
//! `θ_e = f_e(q_c)`, so `θ̇_e = f' q̇_c` and `θ̈_e = f' q̈_c + f'' q̇_c²`, and the generalized
//! force is `τ_c = Σ_{e∈c} f'_e τ_e`. The derivatives below are those of the elementary chain,
//! chain-ruled through `f', f'', f'''` and summed per coordinate.
//!
//! Notation: everything in ground, Plücker at the origin; `s_e` the elementary column, `V, A`
//! velocities and accelerations (offset by −g), `×` / `×*` the motion / force cross products,
//! `I_b` a body's spatial inertia, `h_b = I_b V_b` its momentum, `İ_b = V_b×* I_b − I_b V_b×`,
//! `(h ×̄) u = u ×* h`, and `x · f` the motion–force pairing. Perturbing `θ_e` moves the subtree
//! below it rigidly, and a rigid transport (`δX = s × X` for every motion, force and inertia)
//! leaves `τ_j = S_j · F_j` unchanged, so only the deviations from transport count:
//!
//! ```text
//! per elementary axis e (λ: the link before it; b: any body below it):
//!   u_e = V_λ × s_e                  = ∂V_b/∂θ_e − s_e × V_b
//!   ψ_e = A_λ × s_e + V_λ × u_e      = ∂A_b/∂θ_e − s_e × A_b − u_e × V_b
//!   ∂V_b/∂θ̇_e = s_e,   ∂A_b/∂θ̇_e = 2 u_e + s_e × V_b,   ∂A_b/∂θ̈_e = s_e
//! per coordinate d, summed over its axes (chain rule through θ̇ = f' q̇, θ̈ = f' q̈ + f'' q̇²):
//!   S_d = Σ f' s_e,   U_d = Σ (f' u_e + f'' q̇ s_e),
//!   Ψ_d = Σ (f' ψ_e + 2 f'' q̇ u_e + (f'' q̈ + f''' q̇²) s_e)
//! per body K, summed over its subtree:
//!   IC = Σ I_b,   QC = Σ (İ_b + h_b ×̄),   Fx = Σ f_ext,b,
//!   GC = Σ_bands ∂(band wrench)/∂(motion of its body),   F = K's joint wrench (from rnea)
//! Y_d = IC Ψ_d + QC U_d + S_d ×* Fx − GC S_d
//! ∂τ_c/∂q_d = S_c · Y_d               composites of c's body (c in d's joint or below it)
//!           = S_c · (Y_d + S_d ×* F)  composites of d's body (c above d's joint)
//!   + within one joint: Σ_{e∈c, e'∈d, e' after e} f'_e f'_e' (s_e × s_e') · F
//!                       + δ_cd Σ_{e∈c} f''_e s_e · F
//! ∂τ_c/∂v_d = S_c · (2 IC U_d + QC S_d)   composites of the deeper joint's body
//! ∂τ_c/∂a_d = S_c · IC S_d = M_cd         composites of the deeper joint's body
//! ```
//!
//! Point loads are fixed in ground, so they enter only through `S_d ×* Fx` (the Jacobian
//! turning under them). A band's force follows its attachment point `p`:
//! `δf = K (δp)`, `K = ∂f/∂p = −k ((1 − ℓ₀/ℓ) 1 + (ℓ₀/ℓ) d̂ d̂ᵀ)`, `δp = s_v + s_w × p`, which
//! gives the band's `GC` term. Entries of coordinates on different branches are zero.
//! The cost is one RNEA plus O(nv · depth) six-vector products; nothing allocates.

use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3, Vector6};
use sinew_model::Model;
use sinew_model::model::{AxisDriver, Joint};

use crate::loads::Environment;
use crate::rnea::{Data, rnea};
use crate::spatial::{Force, Motion};

/// A symmetric spatial operator with the shape of a spatial inertia at the origin, ground
/// axes: `[[Io, [h]×], [[h]×ᵀ, m 1]]` (a rigid body's inertia, a sum of them, or its rate).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SpatialSym {
    mass: f64,
    h: Vector3<f64>,
    io: Matrix3<f64>,
}

impl SpatialSym {
    const ZERO: SpatialSym = SpatialSym {
        mass: 0.0,
        h: Vector3::new(0.0, 0.0, 0.0),
        io: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// `self · m` (a force).
    #[inline]
    fn apply(&self, m: &Motion) -> Force {
        Force { n: self.io * m.w + self.h.cross(&m.v), f: m.v * self.mass - self.h.cross(&m.w) }
    }

    #[inline]
    fn add(&mut self, o: &SpatialSym) {
        self.mass += o.mass;
        self.h += o.h;
        self.io += o.io;
    }
}

/// One driven transform axis of a joint, as an elementary 1-DOF joint.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Elementary {
    /// Its coordinate.
    coord: usize,
    /// Its column in ground.
    s: Motion,
    /// `f'` and `f''` of its function at the current `q`.
    d1: f64,
    d2: f64,
}

/// Scratch and results of [`rnea_derivatives`], one per thread.
///
/// Build it once with [`DerivativeData::new`]; the algorithm never allocates.
#[derive(Debug, Clone)]
pub struct DerivativeData {
    /// The inverse-dynamics scratch [`rnea`] filled on the way (`dynamics.tau` is `τ(q, v, a)`).
    pub dynamics: Data,
    /// `∂τ/∂q`, `nv × nv` (row = generalized force, column = coordinate)
    /// \[N·m/rad, N·m/m, N/rad or N/m\].
    pub dtau_dq: DMatrix<f64>,
    /// `∂τ/∂v`, `nv × nv` \[N·m·s/rad, …\].
    pub dtau_dv: DMatrix<f64>,
    /// `∂τ/∂a`: the joint-space mass matrix `M(q)`, `nv × nv`, symmetric \[kg·m², kg·m, kg\].
    pub dtau_da: DMatrix<f64>,
    nv: usize,
    // Per body, over its subtree: IC, İC + its momentum (QC), external wrench, band stiffness.
    inertia: Vec<SpatialSym>,
    inertia_rate: Vec<SpatialSym>,
    momentum: Vec<Force>,
    external: Vec<Force>,
    band_stiffness: Vec<Matrix6<f64>>,
    has_band: Vec<bool>,
    // Per joint: its elementary axes in chain order.
    elementary: Vec<[Elementary; 6]>,
    elementary_len: Vec<usize>,
    // Per coordinate: S, U, Ψ; then, packed for the fill loops (6-vectors as `[w, v]` or
    // `[n, f]`), `col = [Ψ, U, S]`, `row = [a, b, r, 2a, b]` of its body's composites
    // (a = IC S, b = QCᵀ S, r: the external part) and `up = [Φ, Φv]` for the rows above it
    // (Φ = Y + S ×* F, Φv = 2 IC U + QC S).
    s: Vec<Motion>,
    u: Vec<Motion>,
    psi: Vec<Motion>,
    col: Vec<[f64; 18]>,
    row: Vec<[f64; 30]>,
    up: Vec<[f64; 12]>,
}

impl DerivativeData {
    /// Scratch sized for `model`.
    #[must_use]
    pub fn new(model: &Model) -> Self {
        let nb = model.nbodies();
        let nj = model.joints().len();
        let nv = model.nv();
        Self {
            dynamics: Data::new(model),
            dtau_dq: DMatrix::zeros(nv, nv),
            dtau_dv: DMatrix::zeros(nv, nv),
            dtau_da: DMatrix::zeros(nv, nv),
            nv,
            inertia: vec![SpatialSym::ZERO; nb],
            inertia_rate: vec![SpatialSym::ZERO; nb],
            momentum: vec![Force::ZERO; nb],
            external: vec![Force::ZERO; nb],
            band_stiffness: vec![Matrix6::zeros(); nb],
            has_band: vec![false; nb],
            elementary: vec![[Elementary::default(); 6]; nj],
            elementary_len: vec![0; nj],
            s: vec![Motion::ZERO; nv],
            u: vec![Motion::ZERO; nv],
            psi: vec![Motion::ZERO; nv],
            col: vec![[0.0; 18]; nv],
            row: vec![[0.0; 30]; nv],
            up: vec![[0.0; 12]; nv],
        }
    }
}

#[inline]
fn to6(m: &Motion) -> Vector6<f64> {
    Vector6::new(m.w.x, m.w.y, m.w.z, m.v.x, m.v.y, m.v.z)
}

/// Writes a motion as `[w, v]` or a force as `[n, f]` into `out[..6]`.
#[inline]
fn put(out: &mut [f64], a: &Vector3<f64>, b: &Vector3<f64>) {
    out[..3].copy_from_slice(a.as_slice());
    out[3..6].copy_from_slice(b.as_slice());
}

/// Dot product with two accumulators (lets the compiler use both SIMD lanes).
#[inline(always)]
fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut s = [0.0; 2];
    for (x, y) in a.chunks_exact(2).zip(b.chunks_exact(2)) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
    }
    s[0] + s[1]
}

/// The fixed-size sub-array `x[START..START + N]`.
#[inline(always)]
fn part<const START: usize, const N: usize, const M: usize>(x: &[f64; M]) -> &[f64; N] {
    x[START..START + N].try_into().expect("constant bounds")
}

#[inline]
fn force6(x: &Vector6<f64>) -> Force {
    Force { n: Vector3::new(x[0], x[1], x[2]), f: Vector3::new(x[3], x[4], x[5]) }
}

/// `∂(band wrench)/∂(motion of its body)` as a 6×6 matrix (motion `(w, v)` → force `(n, f)`):
/// with `δp = v − p × w`, `δf = K δp` and `δn = δp × f + p × δf`.
fn band_stiffness(p: &Vector3<f64>, f: &Vector3<f64>, k: &Matrix3<f64>) -> Matrix6<f64> {
    let px = p.cross_matrix();
    let pm = p.cross_matrix() * k - f.cross_matrix();
    let mut g = Matrix6::zeros();
    g.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-pm * px));
    g.fixed_view_mut::<3, 3>(0, 3).copy_from(&pm);
    g.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-k * px));
    g.fixed_view_mut::<3, 3>(3, 3).copy_from(k);
    g
}

/// Inverse dynamics and its exact derivatives at `(q, v, a)` under `env`: returns
/// `(∂τ/∂q, ∂τ/∂v, ∂τ/∂a = M(q))`, each `nv × nv`, stored in `data` (with `τ` itself in
/// `data.dynamics.tau`). See the module docs for the equations.
///
/// Gravity may point anywhere; point loads (fixed in ground) act through the turning of the
/// Jacobian, bands also through their pose-dependent force. Exact wherever `τ` is smooth; where
/// it is not, this is the derivative of the piece in use: a spline's `f'''` jumps at its inner
/// knots (its `f''` too at the end knots, where the linear extrapolation starts) and a band's
/// stiffness at its rest length.
///
/// Runs [`forward_kinematics`](sinew_model::forward_kinematics) once, inside [`rnea`], on
/// `data.dynamics.kin`: the muscle functions that take a posed data
/// ([`sinew_model::muscle_capacity_posed`]) can reuse it at the same `q`.
///
/// ```
/// use nalgebra::Vector3;
/// use sinew_dynamics::{DerivativeData, Environment, rnea_derivatives};
/// use sinew_model::testing;
///
/// // The 1 kg pendulum (centre of mass 0.5 m below the pin, I_zz = 0.01 kg·m²):
/// // τ = (m l² + I) θ̈ + m g l sin θ.
/// let model = testing::pendulum().compile().unwrap();
/// let mut data = DerivativeData::new(&model);
/// let env = Environment::gravity(Vector3::new(0.0, -9.80665, 0.0));
/// let (dtau_dq, dtau_dv, dtau_da) = rnea_derivatives(&model, &mut data, &[0.3], &[1.0], &[2.0], &env);
/// assert!((dtau_dq[(0, 0)] - 9.80665 * 0.5 * 0.3_f64.cos()).abs() < 1e-12);
/// assert!(dtau_dv[(0, 0)].abs() < 1e-12);
/// assert!((dtau_da[(0, 0)] - 0.26).abs() < 1e-12);
/// ```
///
/// # Panics
/// On wrong lengths of `q`, `v`, `a` or a `data` of another model (broken invariants).
pub fn rnea_derivatives<'d>(
    model: &Model,
    data: &'d mut DerivativeData,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    env: &Environment,
) -> (&'d DMatrix<f64>, &'d DMatrix<f64>, &'d DMatrix<f64>) {
    assert!(
        data.nv == model.nv() && data.inertia.len() == model.nbodies(),
        "DerivativeData was built for another model"
    );
    // Velocities, accelerations, poses, composite joint wrenches and external wrenches.
    rnea(model, &mut data.dynamics, q, v, a, env);
    data.body_terms(model);
    data.elementary_chains(model, q, v, a);
    data.band_stiffnesses(env);
    data.subtree_composites(model);
    data.coordinate_vectors(model);
    data.fill_matrices(model);
    (&data.dtau_dq, &data.dtau_dv, &data.dtau_da)
}

impl DerivativeData {
    /// Per body (after [`rnea`]): its inertia at the origin, the inertia's rate and its
    /// momentum, its external wrench, and no band stiffness yet.
    fn body_terms(&mut self, model: &Model) {
        let dy = &self.dynamics;
        for joint in model.joints() {
            let b = joint.child.index();
            let body = &dy.inertia[b];
            let (vb, wb) = (dy.velocity[b].v, dy.velocity[b].w);
            let h = body.com * body.mass;
            let io = body.inertia_com
                + (Matrix3::identity() * body.com.norm_squared() - body.com * body.com.transpose()) * body.mass;
            let inertia = SpatialSym { mass: body.mass, h, io };
            // İ = V×* I − I V×: mass 0, ḣ = ω × h + m ν, İo = ω×Io − Io ω× − (h νᵀ + ν hᵀ) + 2 (ν·h) 1.
            let wio = wb.cross_matrix() * io;
            let hv = h * vb.transpose();
            let rate = SpatialSym {
                mass: 0.0,
                h: wb.cross(&h) + vb * body.mass,
                io: wio + wio.transpose() - hv - hv.transpose() + Matrix3::identity() * (2.0 * vb.dot(&h)),
            };
            self.momentum[b] = inertia.apply(&dy.velocity[b]);
            self.inertia[b] = inertia;
            self.inertia_rate[b] = rate;
            self.external[b] = dy.external_force[b];
            self.has_band[b] = false;
        }
    }

    /// Per joint: its elementary chain (driven translations, then driven rotations) with each
    /// axis's column, and per coordinate the sums `S`, `U` and `Ψ` over its axes.
    fn elementary_chains(&mut self, model: &Model, q: &[f64], v: &[f64], a: &[f64]) {
        let dy = &self.dynamics;
        let kin = &dy.kin;
        for (k, joint) in model.joints().iter().enumerate() {
            let (p, b) = (joint.parent.index(), joint.child.index());
            let rf = kin.world_from_parent_frame[k].rotation;
            let origin_m = kin.world_from_joint_frame[k].translation.vector;
            for c in joint.q_start..joint.q_start + joint.nq {
                self.s[c] = Motion { w: kin.coord_angular[c], v: kin.coord_linear0[c] };
                self.u[c] = Motion::ZERO;
                self.psi[c] = Motion::ZERO;
            }
            let mut vel = dy.velocity[p];
            let mut acc = dy.acceleration[p];
            let mut n = 0;
            for i in [3, 4, 5, 0, 1, 2] {
                let AxisDriver::Coordinate { coordinate, function } = &joint.axes[i].driver else { continue };
                let c = coordinate.index();
                let av = kin.axis_values[k][i];
                // The third derivative of the axis function (a spline's or a polynomial's; zero
                // for linear and constant ones).
                let d3 = function.eval3(q[c]).3;
                let s = if i < 3 {
                    let w = rf * kin.joint_rotation_axes[k][i];
                    Motion { w, v: origin_m.cross(&w) }
                } else {
                    Motion { w: Vector3::zeros(), v: rf * joint.axes[i].direction }
                };
                let (qd, qdd) = (v[c], a[c]);
                let theta_d = av.d1 * qd;
                let theta_dd = av.d1 * qdd + av.d2 * qd * qd;
                let u = vel.cross_motion(&s);
                let psi = acc.cross_motion(&s) + vel.cross_motion(&u);
                self.u[c] += u * av.d1 + s * (av.d2 * qd);
                self.psi[c] += psi * av.d1 + u * (2.0 * av.d2 * qd) + s * (av.d2 * qdd + d3 * qd * qd);
                acc += s * theta_dd + u * theta_d;
                vel += s * theta_d;
                self.elementary[k][n] = Elementary { coord: c, s, d1: av.d1, d2: av.d2 };
                n += 1;
            }
            self.elementary_len[k] = n;
            debug_assert!((to6(&(vel - dy.velocity[b]))).norm() <= 1e-9 * (1.0 + to6(&vel).norm()));
            debug_assert!((to6(&(acc - dy.acceleration[b]))).norm() <= 1e-9 * (1.0 + to6(&acc).norm()));
        }
    }

    /// Bands: the stiffness of their wrench with respect to the motion of their body.
    fn band_stiffnesses(&mut self, env: &Environment) {
        let kin = &self.dynamics.kin;
        for band in env.bands.iter().filter(|b| b.body.index() != 0) {
            let p = sinew_model::kinematics::body_point_in_world(kin, band.body, &band.attachment);
            let d = p - band.anchor;
            let len = d.norm();
            if len <= band.rest_length || len == 0.0 {
                continue;
            }
            let f = band.force_at(&p);
            let dh = d / len;
            let ratio = band.rest_length / len;
            let kmat = (Matrix3::identity() * (1.0 - ratio) + dh * dh.transpose() * ratio) * -band.stiffness;
            let b = band.body.index();
            if !self.has_band[b] {
                self.band_stiffness[b] = Matrix6::zeros();
                self.has_band[b] = true;
            }
            self.band_stiffness[b] += band_stiffness(&p, &f, &kmat);
        }
    }

    /// Backward over the joints: each body's terms summed over its subtree (the composites).
    fn subtree_composites(&mut self, model: &Model) {
        for joint in model.joints().iter().rev() {
            let (p, b) = (joint.parent.index(), joint.child.index());
            if p == 0 {
                continue;
            }
            let (ib, rb, mb, eb) = (self.inertia[b], self.inertia_rate[b], self.momentum[b], self.external[b]);
            self.inertia[p].add(&ib);
            self.inertia_rate[p].add(&rb);
            self.momentum[p] += mb;
            self.external[p] += eb;
            if self.has_band[b] {
                let g = self.band_stiffness[b];
                if self.has_band[p] {
                    self.band_stiffness[p] += g;
                } else {
                    self.band_stiffness[p] = g;
                    self.has_band[p] = true;
                }
            }
        }
    }

    /// Per coordinate: the row vectors of its body's composites and its column forces, packed
    /// into `col`, `row` and `up` for the fill.
    fn coordinate_vectors(&mut self, model: &Model) {
        let dy = &self.dynamics;
        for joint in model.joints() {
            let b = joint.child.index();
            let (ic, rc, hc, xc, fb) =
                (&self.inertia[b], &self.inertia_rate[b], &self.momentum[b], &self.external[b], &dy.joint_force[b]);
            for c in joint.q_start..joint.q_start + joint.nq {
                let (s, u, psi) = (self.s[c], self.u[c], self.psi[c]);
                let row_a = ic.apply(&s);
                let row_b = rc.apply(&s) - s.cross_force(hc);
                let mut row_r = -s.cross_force(xc);
                let mut phi = s.cross_force(&(*fb + *xc)) + ic.apply(&psi) + rc.apply(&u) + u.cross_force(hc);
                if self.has_band[b] {
                    let g = &self.band_stiffness[b];
                    row_r -= force6(&(g.transpose() * to6(&s)));
                    phi -= force6(&(g * to6(&s)));
                }
                let phi_v = ic.apply(&u) * 2.0 + rc.apply(&s) + s.cross_force(hc);
                let col = &mut self.col[c];
                put(&mut col[0..], &psi.w, &psi.v);
                put(&mut col[6..], &u.w, &u.v);
                put(&mut col[12..], &s.w, &s.v);
                let row = &mut self.row[c];
                put(&mut row[0..], &row_a.n, &row_a.f);
                put(&mut row[6..], &row_b.n, &row_b.f);
                put(&mut row[12..], &row_r.n, &row_r.f);
                put(&mut row[18..], &(row_a.n * 2.0), &(row_a.f * 2.0));
                put(&mut row[24..], &row_b.n, &row_b.f);
                let up = &mut self.up[c];
                put(&mut up[0..], &phi.n, &phi.f);
                put(&mut up[6..], &phi_v.n, &phi_v.f);
            }
        }
    }

    /// Fill: each joint's own block, then its blocks with every joint above it. Entries of
    /// coordinates on different branches stay zero.
    fn fill_matrices(&mut self, model: &Model) {
        let joints = model.joints();
        let mut blocks = Blocks {
            nv: self.nv,
            dq: self.dtau_dq.as_mut_slice(),
            dv: self.dtau_dv.as_mut_slice(),
            da: self.dtau_da.as_mut_slice(),
        };
        blocks.clear();
        let (row, col, up) = (&self.row[..], &self.col[..], &self.up[..]);
        for (k, joint) in joints.iter().enumerate() {
            let coords = joint.q_start..joint.q_start + joint.nq;
            blocks.own_block(coords.clone(), row, col);
            let fb = &self.dynamics.joint_force[joint.child.index()];
            blocks.within_joint(&self.elementary[k][..self.elementary_len[k]], fb);
            blocks.with_joints_above(joints, joint, coords, row, col, up);
        }
    }
}

/// `∂τ/∂q`, `∂τ/∂v` and `M` as column-major slices (`nv × nv`), filled block by block.
struct Blocks<'a> {
    nv: usize,
    dq: &'a mut [f64],
    dv: &'a mut [f64],
    da: &'a mut [f64],
}

impl Blocks<'_> {
    /// All entries zero. (A slice fill is a memset; nalgebra's `fill` walks an iterator.)
    #[inline]
    fn clear(&mut self) {
        self.dq.fill(0.0);
        self.dv.fill(0.0);
        self.da.fill(0.0);
    }

    /// A joint's block with itself (`coords` its coordinates): `dq = a·Ψ + b·U + r·S`,
    /// `dv = 2a·U + b·S`, `M = a·S` of this body's composites.
    #[inline]
    fn own_block(&mut self, coords: std::ops::Range<usize>, row: &[[f64; 30]], col: &[[f64; 18]]) {
        let nv = self.nv;
        for c in coords.clone() {
            let row = &row[c];
            for d in coords.clone() {
                let col = &col[d];
                self.dq[c + d * nv] = dot::<18>(part::<0, 18, 30>(row), col);
                self.dv[c + d * nv] = dot::<12>(part::<18, 12, 30>(row), part::<6, 12, 18>(col));
                if d >= c {
                    let m = dot::<6>(part::<0, 6, 30>(row), part::<12, 6, 18>(col));
                    self.da[c + d * nv] = m;
                    self.da[d + c * nv] = m;
                }
            }
        }
    }

    /// Same joint: an elementary axis turns the ones before it in the chain (the wrench `fb`
    /// transported with it), and `τ_c = Σ f' τ_e` adds `f'' τ_e` on the diagonal.
    #[inline]
    fn within_joint(&mut self, elems: &[Elementary], fb: &Force) {
        let nv = self.nv;
        for (i, e) in elems.iter().enumerate() {
            self.dq[e.coord * (nv + 1)] += e.d2 * e.s.dot(fb);
            for e2 in &elems[i + 1..] {
                self.dq[e.coord + e2.coord * nv] += e.d1 * e2.d1 * e.s.cross_motion(&e2.s).dot(fb);
            }
        }
    }

    /// A joint's blocks with every joint above it (`c` of this joint is below `d`).
    #[inline]
    fn with_joints_above(
        &mut self,
        joints: &[Joint],
        joint: &Joint,
        coords: std::ops::Range<usize>,
        row: &[[f64; 30]],
        col: &[[f64; 18]],
        up: &[[f64; 12]],
    ) {
        let nv = self.nv;
        let mut p = joint.parent.index();
        while p != 0 {
            let above = &joints[p - 1];
            for c in coords.clone() {
                let (row, up) = (&row[c], &up[c]);
                for d in above.q_start..above.q_start + above.nq {
                    let col = &col[d];
                    let s = part::<12, 6, 18>(col);
                    self.dq[c + d * nv] = dot::<18>(part::<0, 18, 30>(row), col);
                    self.dq[d + c * nv] = dot::<6>(s, part::<0, 6, 12>(up));
                    self.dv[c + d * nv] = dot::<12>(part::<18, 12, 30>(row), part::<6, 12, 18>(col));
                    self.dv[d + c * nv] = dot::<6>(s, part::<6, 6, 12>(up));
                    let m = dot::<6>(part::<0, 6, 30>(row), s);
                    self.da[c + d * nv] = m;
                    self.da[d + c * nv] = m;
                }
            }
            p = above.parent.index();
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DVector, Vector3};
    use sinew_model::spec::{CoordinateSpec, JointSpec, MotionType, OffsetFrameSpec, TransformAxisSpec};
    use sinew_model::{BodyId, FunctionSpec, ModelSpec, testing};

    use super::*;
    use crate::loads::{Band, PointLoad};

    /// A tiny LCG (Knuth's MMIX constants): uniform numbers in `[lo, hi)`.
    struct Lcg(u64);

    impl Lcg {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            #[allow(clippy::cast_precision_loss)]
            let unit = (self.0 >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * unit
        }

        fn vector(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
            (0..n).map(|_| self.uniform(lo, hi)).collect()
        }
    }

    /// Largest entry error of `analytic` against `fd`, relative to `fd`'s largest entry (≥ 1).
    fn relative_error(analytic: &DMatrix<f64>, fd: &DMatrix<f64>) -> f64 {
        (analytic - fd).amax() / fd.amax().max(1.0)
    }

    /// Max relative errors of ∂τ/∂q, ∂τ/∂v, ∂τ/∂a against central differences of `rnea` (own
    /// `Data`), and of `M` against unit-acceleration RNEA calls; asserts `M` is symmetric.
    fn check(model: &Model, q: &[f64], v: &[f64], a: &[f64], env: &Environment) -> [f64; 4] {
        let nv = model.nv();
        let mut deriv = DerivativeData::new(model);
        let (dq, dv, da) = rnea_derivatives(model, &mut deriv, q, v, a, env);
        let (dq, dv, da) = (dq.clone(), dv.clone(), da.clone());
        let mut fd_data = Data::new(model);
        let tau = rnea(model, &mut fd_data, q, v, a, env).clone();
        assert!((&deriv.dynamics.tau - &tau).amax() == 0.0, "τ is left in data.dynamics");
        // τ is quadratic in v and linear in a, so central differences are exact there and a
        // large step only cuts rounding; q needs a small one.
        let steps = [1e-6, 1e-3, 1e-3];
        let mut fd = [DMatrix::zeros(nv, nv), DMatrix::zeros(nv, nv), DMatrix::zeros(nv, nv)];
        let mut m_unit = DMatrix::zeros(nv, nv);
        let tau_a0: DVector<f64> = rnea(model, &mut fd_data, q, v, &vec![0.0; nv], env).clone();
        for j in 0..nv {
            for (which, fd_m) in fd.iter_mut().enumerate() {
                let mut plus = [q.to_vec(), v.to_vec(), a.to_vec()];
                let mut minus = plus.clone();
                let h = steps[which];
                plus[which][j] += h;
                minus[which][j] -= h;
                let tp = rnea(model, &mut fd_data, &plus[0], &plus[1], &plus[2], env).clone();
                let tm = rnea(model, &mut fd_data, &minus[0], &minus[1], &minus[2], env);
                fd_m.set_column(j, &((tp - tm) / (2.0 * h)));
            }
            let mut unit = vec![0.0; nv];
            unit[j] = 1.0;
            let t = rnea(model, &mut fd_data, q, v, &unit, env);
            m_unit.set_column(j, &(t - &tau_a0));
        }
        assert_eq!(da, da.transpose(), "M is symmetric");
        [
            relative_error(&dq, &fd[0]),
            relative_error(&dv, &fd[1]),
            relative_error(&da, &fd[2]),
            relative_error(&da, &m_unit),
        ]
    }

    fn assert_small(what: &str, errors: [f64; 4]) {
        let tol = 1e-6;
        assert!(errors.iter().all(|e| *e <= tol), "{what}: errors (dq, dv, da, M) = {errors:?} > {tol}");
    }

    fn axis(axis: [f64; 3], coordinate: Option<&str>, function: FunctionSpec) -> TransformAxisSpec {
        TransformAxisSpec { axis, coordinate: coordinate.map(str::to_owned), function }
    }

    fn coordinate(name: &str, motion_type: MotionType) -> CoordinateSpec {
        CoordinateSpec {
            name: name.to_owned(),
            motion_type,
            range: [-2.0, 2.0],
            default_value: 0.0,
            default_speed: 0.0,
            clamped: false,
            locked: false,
        }
    }

    fn spline(y: [f64; 5]) -> FunctionSpec {
        FunctionSpec::SimmSpline { x: vec![-1.5, -0.6, 0.0, 0.7, 1.5], y: y.to_vec() }
    }

    fn linear(slope: f64, intercept: f64) -> FunctionSpec {
        FunctionSpec::Linear { slope, intercept }
    }

    fn polynomial(coefficients: &[f64]) -> FunctionSpec {
        FunctionSpec::Polynomial { coefficients: coefficients.to_vec() }
    }

    fn constant(value: f64) -> FunctionSpec {
        FunctionSpec::Constant { value }
    }

    /// The two-link arm with OpenSim-style custom joints: a three-coordinate shoulder whose
    /// oblique rotations and translations are splines of its coordinates (one coordinate drives
    /// a rotation and a translation), an elbow whose second rotation and third translation are
    /// polynomials of it (as Rajagopal 2023's knee: their third derivatives enter `∂τ/∂q`), and
    /// a side branch on the upper arm with a rotation and a slide.
    fn custom_arm() -> Model {
        let mut spec: ModelSpec = testing::two_link_arm();
        spec.muscles.clear();
        spec.groups.clear();
        let rot = MotionType::Rotational;
        let shoulder = &mut spec.joints[0];
        shoulder.parent.orientation = [0.2, -0.1, 0.3];
        shoulder.child.orientation = [-0.1, 0.25, 0.0];
        shoulder.coordinates = vec![coordinate("shoulder", rot), coordinate("s2", rot), coordinate("s3", rot)];
        shoulder.axes = [
            axis([0.2, 0.1, 1.0], Some("shoulder"), linear(1.0, 0.0)),
            axis([1.0, -0.3, 0.2], Some("s2"), spline([-1.2, -0.5, 0.1, 0.6, 1.0])),
            axis([0.0, 1.0, 0.4], Some("s3"), linear(-0.7, 0.2)),
            axis([1.0, 0.0, 0.0], Some("shoulder"), spline([0.02, -0.01, 0.0, 0.03, 0.01])),
            axis([0.0, 1.0, 0.0], None, constant(0.05)),
            axis([0.0, 0.0, 1.0], Some("s2"), linear(0.04, 0.0)),
        ];
        let elbow = &mut spec.joints[1];
        elbow.parent.orientation = [0.0, 0.3, 0.0];
        elbow.axes = [
            axis([0.1, 0.0, 1.0], Some("elbow"), linear(0.9, 0.05)),
            axis([1.0, 0.0, 0.0], Some("elbow"), polynomial(&[0.03, -0.08, 0.12, 0.25, 0.1])),
            axis([0.0, 1.0, 0.0], None, constant(0.0)),
            axis([1.0, 0.0, 0.0], Some("elbow"), spline([0.0, 0.01, 0.015, -0.01, 0.0])),
            axis([0.0, 1.0, 0.0], Some("elbow"), spline([-0.02, 0.0, 0.01, 0.012, 0.0])),
            axis([0.0, 0.0, 1.0], Some("elbow"), polynomial(&[0.004, -0.006, 0.01, 0.0])),
        ];
        spec.bodies.push(sinew_model::spec::BodySpec {
            name: "side".to_owned(),
            mass: 0.7,
            mass_center: [0.05, 0.02, -0.03],
            inertia: [0.004, 0.003, 0.002, 0.0005, -0.0002, 0.0001],
        });
        spec.joints.push(JointSpec {
            name: "side".to_owned(),
            parent: OffsetFrameSpec {
                body: "upper_arm".to_owned(),
                translation: [0.05, -0.1, 0.02],
                orientation: [0.1, 0.0, -0.2],
            },
            child: OffsetFrameSpec { body: "side".to_owned(), translation: [0.0, 0.01, 0.0], orientation: [0.0; 3] },
            coordinates: vec![coordinate("side_angle", rot), coordinate("side_slide", MotionType::Translational)],
            axes: [
                axis([0.0, 1.0, 0.0], Some("side_angle"), linear(1.0, 0.0)),
                axis([1.0, 0.0, 0.0], None, constant(0.0)),
                axis([0.0, 0.0, 1.0], None, constant(0.0)),
                axis([0.6, 0.8, 0.0], Some("side_slide"), linear(1.0, 0.0)),
                axis([0.0, 1.0, 0.0], Some("side_angle"), spline([0.0, 0.01, 0.0, -0.01, 0.02])),
                axis([0.0, 0.0, 1.0], None, constant(0.0)),
            ],
        });
        spec.compile().unwrap()
    }

    fn random_state(rng: &mut Lcg, nv: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        (rng.vector(nv, -1.4, 1.4), rng.vector(nv, -2.0, 2.0), rng.vector(nv, -5.0, 5.0))
    }

    #[test]
    fn pendulum_matches_the_closed_form() {
        let model = testing::pendulum().compile().unwrap();
        let mut data = DerivativeData::new(&model);
        let g = 9.80665;
        let env = Environment::gravity(Vector3::new(0.0, -g, 0.0));
        // τ = m l² θ̈ + I θ̈ + m g l sin θ with m = 1, l = 0.5, I_zz = 0.01.
        let theta = 0.7;
        let (dq, dv, da) = rnea_derivatives(&model, &mut data, &[theta], &[1.3], &[-0.4], &env);
        assert!((dq[(0, 0)] - g * 0.5 * theta.cos()).abs() < 1e-12);
        assert!(dv[(0, 0)].abs() < 1e-12);
        assert!((da[(0, 0)] - (0.25 + 0.01)).abs() < 1e-12);
    }

    #[test]
    fn pendulum_and_two_link_arm_match_finite_differences() {
        let mut rng = Lcg(7);
        for spec in [testing::pendulum(), testing::two_link_arm()] {
            let model = spec.compile().unwrap();
            for _ in 0..5 {
                let (q, v, a) = random_state(&mut rng, model.nv());
                let g = Vector3::new(rng.uniform(-3.0, 3.0), rng.uniform(-10.0, -8.0), rng.uniform(-3.0, 3.0));
                assert_small(model.name(), check(&model, &q, &v, &a, &Environment::gravity(g)));
            }
        }
    }

    #[test]
    fn custom_joints_match_finite_differences_with_loads_and_bands() {
        let model = custom_arm();
        assert_eq!(model.nv(), 6);
        let mut rng = Lcg(2024);
        let forearm = model.body_id("forearm").unwrap();
        let side = model.body_id("side").unwrap();
        let mut worst = [0.0_f64; 4];
        for trial in 0..12 {
            let (q, v, a) = random_state(&mut rng, model.nv());
            let g = Vector3::new(rng.uniform(-4.0, 4.0), rng.uniform(-10.0, -8.0), rng.uniform(-4.0, 4.0));
            let loads = [
                PointLoad {
                    body: forearm,
                    point: Vector3::new(rng.uniform(-0.5, 0.5), rng.uniform(0.5, 1.5), rng.uniform(-0.5, 0.5)),
                    force: Vector3::new(rng.uniform(-50.0, 50.0), rng.uniform(-50.0, 50.0), rng.uniform(-50.0, 50.0)),
                    torque: Vector3::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)),
                },
                PointLoad {
                    body: side,
                    point: Vector3::new(0.1, 1.2, 0.0),
                    force: Vector3::new(3.0, -20.0, 7.0),
                    torque: Vector3::zeros(),
                },
            ];
            let bands = [
                // Stretched (rest length well below the distance) and a zero-rest-length spring.
                Band {
                    body: forearm,
                    attachment: Vector3::new(0.02, -0.2, 0.01),
                    anchor: Vector3::new(1.5, 3.0, -1.0),
                    stiffness: 300.0,
                    rest_length: 0.3,
                },
                Band {
                    body: side,
                    attachment: Vector3::new(0.0, 0.05, 0.0),
                    anchor: Vector3::new(-0.4, 0.9, 0.5),
                    stiffness: 80.0,
                    rest_length: 0.0,
                },
            ];
            let envs = [
                Environment::gravity(g),
                Environment { gravity: g, loads: &loads, bands: &[] },
                Environment { gravity: g, loads: &loads, bands: &bands },
            ];
            for env in &envs {
                let errors = check(&model, &q, &v, &a, env);
                assert_small(&format!("custom arm, trial {trial}"), errors);
                for (w, e) in worst.iter_mut().zip(errors) {
                    *w = w.max(e);
                }
            }
        }
        eprintln!("custom arm: max relative errors (dq, dv, da, M) = {worst:?}");
    }

    #[test]
    fn other_branches_do_not_couple() {
        let model = custom_arm();
        let mut data = DerivativeData::new(&model);
        let q = [0.3, -0.2, 0.5, 0.8, -0.4, 0.05];
        let env = Environment::gravity(Vector3::new(0.0, -9.8, 0.0));
        let (dq, dv, da) = rnea_derivatives(&model, &mut data, &q, &[0.5; 6], &[1.0; 6], &env);
        // The elbow (coordinate 3) and the side branch (4, 5) share only the shoulder.
        for (c, d) in [(3, 4), (3, 5), (4, 3), (5, 3)] {
            assert_eq!((dq[(c, d)], dv[(c, d)], da[(c, d)]), (0.0, 0.0, 0.0));
        }
        let _ = BodyId::GROUND;
    }
}
