//! The active-set QP against Clarabel (an interior-point solver, used only as a test oracle)
//! on random problems, degenerate cases, warm starts and envelope-theorem sensitivities.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT,
};
use nalgebra::DMatrix;
use sinew_solver::qp::{ActiveSetSolver, BoundState, BoxLsq, QpOptions, QpStatus};

struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

struct Problem {
    c: DMatrix<f64>,
    target: Vec<f64>,
    weight: Vec<f64>,
    reg: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Problem {
    fn view(&self) -> BoxLsq<'_> {
        BoxLsq {
            c: &self.c,
            target: &self.target,
            weight: &self.weight,
            regularization: &self.reg,
            lower: &self.lower,
            upper: &self.upper,
        }
    }

    /// A muscle-like problem: m joints, n muscles with moment arms of a few cm, forces
    /// 0..F0 (some with a passive floor), plus `nc` unbounded-above contact weights.
    fn random(rng: &mut Lcg, m: usize, n: usize, nc: usize, eps: f64, torque_scale: f64) -> Self {
        let nt = n + nc;
        let mut c = DMatrix::zeros(m, nt);
        for j in 0..n {
            // Each muscle crosses 1..3 joints.
            for _ in 0..1 + (rng.uniform(0.0, 3.0) as usize) {
                let i = rng.uniform(0.0, m as f64) as usize % m;
                c[(i, j)] = rng.uniform(-0.06, 0.06);
            }
        }
        for j in n..nt {
            for i in 0..m {
                c[(i, j)] = rng.uniform(-0.5, 1.0);
            }
        }
        let f0: Vec<f64> = (0..n).map(|_| rng.uniform(100.0, 3000.0)).collect();
        let mut lower = vec![0.0; nt];
        let mut upper = vec![f64::INFINITY; nt];
        let mut reg = vec![1e-4; nt];
        for j in 0..n {
            lower[j] = if rng.uniform(0.0, 1.0) < 0.3 { rng.uniform(0.0, 0.1) * f0[j] } else { 0.0 };
            upper[j] = f0[j];
            reg[j] = eps / (f0[j] * f0[j]);
        }
        let target = (0..m).map(|_| rng.uniform(-torque_scale, torque_scale)).collect();
        let weight = (0..m).map(|i| if i < 2 { 10.0 } else { 1.0 }).collect();
        Self { c, target, weight, reg, lower, upper }
    }
}

/// Clarabel on the same problem (variables z = (x, r), ½ zᵀ P z with P = 2 diag(d, w),
/// C x + r = τ, l ≤ x ≤ u), then a dense crossover polish. Returns (x, value).
fn clarabel(p: &Problem) -> (Vec<f64>, f64) {
    // Solve in scaled variables x = s x̃ (s = the finite upper bound), which an interior-point
    // method needs for forces of thousands of newtons with 1e-9 weights.
    let n = p.c.ncols();
    let sc: Vec<f64> =
        (0..n).map(|j| if p.upper[j].is_finite() { p.upper[j].abs().max(1.0) } else { 1000.0 }).collect();
    let mut c = p.c.clone();
    for j in 0..n {
        c.column_mut(j).scale_mut(sc[j]);
    }
    let scaled = Problem {
        c,
        target: p.target.clone(),
        weight: p.weight.clone(),
        reg: (0..n).map(|j| p.reg[j] * sc[j] * sc[j]).collect(),
        lower: (0..n).map(|j| p.lower[j] / sc[j]).collect(),
        upper: (0..n).map(|j| p.upper[j] / sc[j]).collect(),
    };
    let (x, _) = clarabel_unscaled(&scaled);
    polish(p, &(0..n).map(|j| x[j] * sc[j]).collect::<Vec<_>>())
}

fn clarabel_unscaled(p: &Problem) -> (Vec<f64>, f64) {
    let (m, n) = (p.c.nrows(), p.c.ncols());
    let nz = n + m;
    // P diagonal.
    let pdiag: Vec<f64> = p.reg.iter().chain(&p.weight).map(|v| 2.0 * v).collect();
    let pm = CscMatrix::new(nz, nz, (0..=nz).collect(), (0..nz).collect(), pdiag);
    let q = vec![0.0; nz];
    // Rows: m equalities, then bounds −x ≤ −l (finite l), x ≤ u (finite u).
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    for i in 0..m {
        let mut r: Vec<(usize, f64)> = (0..n).filter(|&j| p.c[(i, j)] != 0.0).map(|j| (j, p.c[(i, j)])).collect();
        r.push((n + i, 1.0));
        rows.push((r, p.target[i]));
    }
    let mut nbound = 0;
    for j in 0..n {
        if p.lower[j].is_finite() {
            rows.push((vec![(j, -1.0)], -p.lower[j]));
            nbound += 1;
        }
        if p.upper[j].is_finite() {
            rows.push((vec![(j, 1.0)], p.upper[j]));
            nbound += 1;
        }
    }
    // Rows → CSC by columns.
    let nr = rows.len();
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nz];
    for (ri, (r, _)) in rows.iter().enumerate() {
        for &(j, v) in r {
            cols[j].push((ri, v));
        }
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for col in &cols {
        for &(r, v) in col {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(nr, nz, colptr, rowval, nzval);
    let b: Vec<f64> = rows.iter().map(|(_, b)| *b).collect();
    let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(m), NonnegativeConeT(nbound)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-11)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .tol_ktratio(1e-10)
        .max_iter(400)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&pm, &q, &a, &b, &cones, settings).unwrap();
    solver.solve();
    // Interior-point solvers stall short of very tight tolerances; the near-optimal point they
    // return is still what we start the crossover from.
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved | SolverStatus::InsufficientProgress
        ),
        "{:?}",
        solver.solution.status
    );
    let z = solver.solution.x.clone();
    let value = (0..n).map(|j| p.reg[j] * z[j] * z[j]).sum::<f64>()
        + (0..m).map(|i| p.weight[i] * z[n + i] * z[n + i]).sum::<f64>();
    (z[..n].to_vec(), value)
}

/// Crossover: an interior-point solution is accurate to ~1e-5 relative in x. Starting from its
/// active set, solve the KKT system of the free variables with a dense Cholesky, move variables
/// that leave their bounds onto them and free bound variables whose multiplier has the wrong
/// sign, until the KKT conditions hold — a dense reference implementation, independent of the
/// solver under test. Returns the polished x and its value.
fn polish(p: &Problem, x_ip: &[f64]) -> (Vec<f64>, f64) {
    let (m, n) = (p.c.nrows(), p.c.ncols());
    let w = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&p.weight));
    let h = p.c.transpose() * &w * &p.c + DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&p.reg));
    let g = p.c.transpose() * &w * nalgebra::DVector::from_column_slice(&p.target);
    let scale = |j: usize| if p.upper[j].is_finite() { p.upper[j].abs().max(1.0) } else { 1000.0 };
    let mut x: Vec<f64> = x_ip.to_vec();
    let mut free: Vec<bool> = (0..n)
        .map(|j| (x[j] - p.lower[j]).abs() > 1e-5 * scale(j) && (x[j] - p.upper[j]).abs() > 1e-5 * scale(j))
        .collect();
    for j in 0..n {
        if !free[j] {
            x[j] = if (x[j] - p.lower[j]).abs() <= (x[j] - p.upper[j]).abs() { p.lower[j] } else { p.upper[j] };
        }
    }
    for _round in 0..200 {
        let idx: Vec<usize> = (0..n).filter(|&j| free[j]).collect();
        let nf = idx.len();
        let mut hff = DMatrix::zeros(nf, nf);
        let mut rhs = nalgebra::DVector::zeros(nf);
        for (a, &i) in idx.iter().enumerate() {
            rhs[a] = g[i] - (0..n).filter(|&j| !free[j]).map(|j| h[(i, j)] * x[j]).sum::<f64>();
            for (b, &j) in idx.iter().enumerate() {
                hff[(a, b)] = h[(i, j)];
            }
        }
        // Equilibrate (scale rows and columns of H_FF to unit diagonal), solve, refine twice.
        let dscale: Vec<f64> = (0..nf).map(|a| 1.0 / hff[(a, a)].sqrt()).collect();
        let mut hs = hff.clone();
        for a in 0..nf {
            for b in 0..nf {
                hs[(a, b)] *= dscale[a] * dscale[b];
            }
        }
        let chol = hs.clone().cholesky().expect("regularized problems are strictly convex");
        let rs = nalgebra::DVector::from_iterator(nf, (0..nf).map(|a| rhs[a] * dscale[a]));
        let mut z = chol.solve(&rs);
        for _ in 0..2 {
            let e = &rs - &hs * &z;
            z += chol.solve(&e);
        }
        let xf = nalgebra::DVector::from_iterator(nf, (0..nf).map(|a| z[a] * dscale[a]));
        // Variables that left their bounds go onto them (the worst one), then re-solve.
        let mut worst: Option<(usize, f64, f64)> = None;
        for (a, &j) in idx.iter().enumerate() {
            let over = ((p.lower[j] - xf[a]).max(xf[a] - p.upper[j])) / scale(j);
            if over > 0.0 && worst.is_none_or(|w| over > w.1) {
                worst = Some((j, over, if xf[a] < p.lower[j] { p.lower[j] } else { p.upper[j] }));
            }
        }
        if let Some((j, _, b)) = worst {
            free[j] = false;
            x[j] = b;
            continue;
        }
        for (a, &j) in idx.iter().enumerate() {
            x[j] = xf[a];
        }
        // Multipliers of bound variables: gradient of ½ xᵀHx − gᵀx.
        let mut wrong = None;
        for j in (0..n).filter(|&j| !free[j] && p.lower[j] != p.upper[j]) {
            let grad = (0..n).map(|k| h[(j, k)] * x[k]).sum::<f64>() - g[j];
            let tol = 1e-10 * (1.0 + g[j].abs());
            let bad = if x[j] == p.lower[j] { grad < -tol } else { grad > tol };
            if bad {
                wrong = Some(j);
            }
        }
        match wrong {
            Some(j) => free[j] = true,
            None => {
                let r: Vec<f64> =
                    (0..m).map(|i| p.target[i] - (0..n).map(|j| p.c[(i, j)] * x[j]).sum::<f64>()).collect();
                let value = (0..n).map(|j| p.reg[j] * x[j] * x[j]).sum::<f64>()
                    + (0..m).map(|i| p.weight[i] * r[i] * r[i]).sum::<f64>();
                return (x, value);
            }
        }
    }
    panic!("crossover did not converge");
}

#[test]
fn random_problems_match_clarabel() {
    let mut rng = Lcg(2392);
    let mut worst_value: f64 = 0.0;
    let mut worst_x: f64 = 0.0;
    let mut worst_kkt: f64 = 0.0;
    let mut worst_excess: f64 = f64::NEG_INFINITY;
    for case in 0..40 {
        // Mix of feasible (small torques) and infeasible (large torques) problems.
        let scale = if case % 2 == 0 { 30.0 } else { 400.0 };
        // ε = 1 (Sinew's default effort weight): with activations of order 1 the effort term
        // stays far below the reserve torques, and the forces are well determined. (At
        // ε = 0.01, d ~ 1e-9, forces are fixed by the data only to a few µN in double
        // precision: both solvers then agree to 3e-6 N, and in value to 1e-15.)
        let p = Problem::random(&mut rng, 23, 92, if case % 3 == 0 { 0 } else { 16 }, 1.0, scale);
        let mut s = ActiveSetSolver::new(23, p.c.ncols());
        let sol = s.solve(&p.view(), &QpOptions::default()).unwrap();
        assert_eq!(sol.status, QpStatus::Optimal, "case {case}");
        let (x, value) = clarabel(&p);
        let rel = (sol.value - value).abs() / value.abs().max(1e-12);
        worst_value = worst_value.max(rel);
        for j in 0..x.len() {
            worst_x = worst_x.max((sol.x[j] - x[j]).abs());
        }
        worst_kkt = worst_kkt.max(sol.kkt_residual);
        worst_excess = worst_excess.max((sol.value - value) / value.abs().max(1e-12));
        // Clarabel can only be as good as ours (ours is a vertex-exact KKT point); measured: ours
        // above Clarabel's by 7.8e-16 relative at most.
        assert!(sol.value <= value * (1.0 + 2e-14), "case {case}: ours {} clarabel {value}", sol.value);
    }
    println!(
        "vs Clarabel (+ dense crossover), 40 random 23 x (92 + 16) problems: value rel {worst_value:.2e}, forces {worst_x:.2e} N, KKT {worst_kkt:.2e}; largest (ours − Clarabel) / Clarabel {worst_excess:.2e}"
    );
    // Measured: value 7.8e-16, forces 2.8e-8 N, KKT 7.0e-12 (docs/validation.md: 4.9e-12).
    assert!(worst_value < 2e-14);
    assert!(worst_x < 1e-6);
    assert!(worst_kkt < 2e-10);
}

#[test]
fn warm_starts_give_the_cold_solution() {
    let mut rng = Lcg(7);
    let mut warm = ActiveSetSolver::new(23, 108);
    let mut cold_iters = 0;
    let mut warm_iters = 0;
    let (mut worst_dv, mut worst_dx) = (0.0_f64, 0.0_f64);
    let base = Problem::random(&mut rng, 23, 92, 16, 1e-2, 60.0);
    for step in 0..20 {
        // A slowly changing problem, like consecutive frames.
        let mut p = Problem {
            c: base.c.clone(),
            target: base.target.clone(),
            weight: base.weight.clone(),
            reg: base.reg.clone(),
            lower: base.lower.clone(),
            upper: base.upper.clone(),
        };
        for (i, t) in p.target.iter_mut().enumerate() {
            *t += 5.0 * (0.3 * f64::from(step) + i as f64).sin();
        }
        p.c *= 1.0 + 0.01 * f64::from(step);
        let w = warm.solve(&p.view(), &QpOptions::default()).unwrap();
        let (wx, wv, wi) = (w.x.to_vec(), w.value, w.iterations);
        let mut cold = ActiveSetSolver::new(23, 108);
        let c = cold.solve(&p.view(), &QpOptions { warm_start: false, ..QpOptions::default() }).unwrap();
        worst_dv = worst_dv.max((wv - c.value).abs() / c.value.abs().max(1.0));
        // Measured 8.3e-17 relative and 3.5e-12 N; ~25× those.
        assert!((wv - c.value).abs() <= 2e-15 * c.value.abs().max(1.0));
        for j in 0..wx.len() {
            worst_dx = worst_dx.max((wx[j] - c.x[j]).abs());
            assert!((wx[j] - c.x[j]).abs() < 1e-10, "step {step} var {j}");
        }
        if step > 0 {
            warm_iters += wi;
            cold_iters += c.iterations;
        }
    }
    println!(
        "iterations over 19 frames: warm {warm_iters}, cold {cold_iters}; warm vs cold: value rel {worst_dv:.2e}, x {worst_dx:.2e} N"
    );
    assert!(warm_iters * 2 < cold_iters);
}

#[test]
fn degenerate_cases() {
    let mut rng = Lcg(99);
    // Rank-deficient C (duplicate columns), a fixed variable (l = u), ε = 0.
    let mut p = Problem::random(&mut rng, 6, 12, 0, 0.0, 50.0);
    let col = p.c.column(0).clone_owned();
    p.c.set_column(1, &col);
    p.lower[3] = 250.0;
    p.upper[3] = 250.0;
    let mut s = ActiveSetSolver::new(6, 12);
    let sol = s.solve(&p.view(), &QpOptions::default()).unwrap();
    assert_eq!(sol.status, QpStatus::Optimal);
    assert_eq!(sol.x[3], 250.0);
    assert_eq!(sol.bounds[3], BoundState::Fixed);
    // ε = 0: the optimal x is not unique; compare the optimal value with Clarabel's own.
    let (_, value) = clarabel_unscaled(&p);
    let rel0 = (sol.value - value).abs() / value.max(1.0);
    // Measured 1.3e-15; held to 1e-11 only: Clarabel's own value (no crossover here) is
    // guaranteed to its gap tolerance, 1e-12 relative.
    assert!(rel0 <= 1e-11, "ε = 0: ours {} clarabel {value}", sol.value);

    // All variables at a bound: torques far beyond capacity.
    let mut p = Problem::random(&mut rng, 6, 12, 0, 1e-2, 1e5);
    p.target.iter_mut().for_each(|t| *t = 1e5_f64.copysign(*t));
    let sol = s.solve(&p.view(), &QpOptions::default()).unwrap();
    let (x, value) = clarabel(&p);
    assert!(sol.bounds.iter().filter(|b| **b != BoundState::Free).count() >= 10, "{:?}", sol.bounds);
    assert!(sol.residual.norm() > 1e4, "large reserve");
    let rel_bound = (sol.value - value).abs() / value;
    let dx_bound = (0..12).map(|j| (sol.x[j] - x[j]).abs()).fold(0.0, f64::max);
    println!(
        "degenerate: ε = 0 value vs Clarabel (no crossover) rel {rel0:.2e}; all at bounds: value rel {rel_bound:.2e}, x {dx_bound:.2e} N"
    );
    // Measured bit for bit (the crossover lands on the same vertex).
    assert!(rel_bound <= 2e-14, "{rel_bound:e}");
    assert!(dx_bound < 1e-9, "{dx_bound:e}");

    // Zero target: everything at its lower bound or zero.
    let mut p = Problem::random(&mut rng, 6, 12, 0, 1e-2, 1.0);
    p.target.iter_mut().for_each(|t| *t = 0.0);
    p.lower.iter_mut().for_each(|l| *l = 0.0);
    let sol = s.solve(&p.view(), &QpOptions::default()).unwrap();
    assert!(sol.x.iter().all(|x| *x == 0.0) && sol.value == 0.0);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let p = Problem::random(&mut Lcg(1), 4, 6, 0, 1e-2, 10.0);
    let mut s = ActiveSetSolver::new(4, 6);
    let mut bad = p.target.clone();
    bad[2] = f64::NAN;
    assert!(s.solve(&BoxLsq { target: &bad, ..p.view() }, &QpOptions::default()).is_err());
    let mut lower = p.lower.clone();
    lower[0] = p.upper[0] + 1.0;
    assert!(s.solve(&BoxLsq { lower: &lower, ..p.view() }, &QpOptions::default()).is_err());
    assert!(s.solve(&BoxLsq { target: &p.target[..3], ..p.view() }, &QpOptions::default()).is_err());
    let w = vec![0.0; 4];
    assert!(s.solve(&BoxLsq { weight: &w, ..p.view() }, &QpOptions::default()).is_err());
}

#[test]
fn envelope_sensitivities_match_finite_differences() {
    let mut rng = Lcg(31);
    let p = Problem::random(&mut rng, 8, 20, 4, 1e-2, 80.0);
    let (m, n) = (8, 24);
    let mut s = ActiveSetSolver::new(m, n);
    let sol = s.solve(&p.view(), &QpOptions::default()).unwrap();
    let dtau: Vec<f64> = (0..m).map(|i| sol.dvalue_dtarget(i)).collect();
    let dc: Vec<(usize, usize, f64)> =
        [(0, 0), (3, 5), (7, 21), (2, 10)].iter().map(|&(i, j)| (i, j, sol.dvalue_dc(i, j))).collect();
    let dl: Vec<f64> = (0..n).map(|j| sol.dvalue_dlower(j)).collect();
    let du: Vec<f64> = (0..n).map(|j| sol.dvalue_dupper(j)).collect();
    let bounds = sol.bounds.to_vec();
    assert!(bounds.contains(&BoundState::Upper) || bounds.contains(&BoundState::Lower));
    let value = |q: &Problem| ActiveSetSolver::new(m, n).solve(&q.view(), &QpOptions::default()).unwrap().value;
    let clone = || Problem {
        c: p.c.clone(),
        target: p.target.clone(),
        weight: p.weight.clone(),
        reg: p.reg.clone(),
        lower: p.lower.clone(),
        upper: p.upper.clone(),
    };
    let h = 1e-6;
    let worst = std::cell::Cell::new(0.0_f64);
    let close = |a: f64, b: f64| {
        let e = (a - b).abs() / (1.0 + a.abs().max(b.abs()));
        worst.set(worst.get().max(e));
        // Measured 2.6e-11 at worst; ~20× that.
        e <= 5e-10
    };
    for i in 0..m {
        let (mut a, mut b) = (clone(), clone());
        a.target[i] += h;
        b.target[i] -= h;
        let fd = (value(&a) - value(&b)) / (2.0 * h);
        assert!(close(dtau[i], fd), "dV/dtau[{i}]: {} vs {fd}", dtau[i]);
    }
    for &(i, j, g) in &dc {
        let (mut a, mut b) = (clone(), clone());
        a.c[(i, j)] += h;
        b.c[(i, j)] -= h;
        let fd = (value(&a) - value(&b)) / (2.0 * h);
        assert!(close(g, fd), "dV/dC[{i},{j}]: {g} vs {fd}");
    }
    for j in 0..n {
        let hb = 1e-4;
        if bounds[j] == BoundState::Lower && p.lower[j] + hb < p.upper[j] {
            let (mut a, mut b) = (clone(), clone());
            a.lower[j] += hb;
            b.lower[j] -= hb;
            let fd = (value(&a) - value(&b)) / (2.0 * hb);
            assert!(close(dl[j], fd), "dV/dl[{j}]: {} vs {fd}", dl[j]);
        }
        if bounds[j] == BoundState::Upper {
            let (mut a, mut b) = (clone(), clone());
            a.upper[j] += hb;
            b.upper[j] -= hb;
            let fd = (value(&a) - value(&b)) / (2.0 * hb);
            assert!(close(du[j], fd), "dV/du[{j}]: {} vs {fd}", du[j]);
        }
    }
    println!("envelope sensitivities vs central differences: max relative error {:.2e}", worst.get());
}

/// Real gait2392 frames (the generic model on OpenSim's SO kinematics of the subject01 walk,
/// ground reactions chosen by the problem): `benches/data/gait2392_frames_38_45.txt`, written
/// by `examples/export_qp_frames.rs`.
fn real_frames() -> Vec<Problem> {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/data/gait2392_frames_38_45.txt"),
    )
    .unwrap();
    let mut lines = text.lines();
    let mut out = Vec::new();
    let nums = |l: &str| l.split_whitespace().map(|x| x.parse::<f64>().unwrap()).collect::<Vec<f64>>();
    while let Some(header) = lines.next() {
        let parts: Vec<usize> = header.split_whitespace().skip(1).map(|x| x.parse().unwrap()).collect();
        let (m, n) = (parts[0], parts[1]);
        let mut c = DMatrix::zeros(m, n);
        for i in 0..m {
            for (j, v) in nums(lines.next().unwrap()).into_iter().enumerate() {
                c[(i, j)] = v;
            }
        }
        let mut v: Vec<Vec<f64>> = (0..5).map(|_| nums(lines.next().unwrap())).collect();
        let upper = v.pop().unwrap();
        let lower = v.pop().unwrap();
        let reg = v.pop().unwrap();
        let weight = v.pop().unwrap();
        let target = v.pop().unwrap();
        out.push(Problem { c, target, weight, reg, lower, upper });
    }
    out
}

#[test]
fn real_gait2392_frames_match_clarabel() {
    let frames = real_frames();
    assert_eq!(frames.len(), 8);
    let mut solver = ActiveSetSolver::new(frames[0].c.nrows(), frames[0].c.ncols());
    let (mut worst_value, mut worst_x, mut worst_kkt) = (0.0_f64, 0.0_f64, 0.0_f64);
    for p in &frames {
        // Warm-started from the previous frame, as in a run.
        let sol = solver.solve(&p.view(), &QpOptions::default()).unwrap();
        assert_eq!(sol.status, QpStatus::Optimal);
        let (x, value) = clarabel(p);
        worst_value = worst_value.max((sol.value - value).abs() / value.abs().max(1e-12));
        for j in 0..x.len() {
            worst_x = worst_x.max((sol.x[j] - x[j]).abs());
        }
        worst_kkt = worst_kkt.max(sol.kkt_residual);
    }
    println!(
        "real gait2392 frames (23 x 124) vs Clarabel + crossover: value rel {worst_value:.2e}, forces {worst_x:.2e} N, KKT {worst_kkt:.2e}"
    );
    // Measured: value bit for bit, forces 2.5e-10 N, KKT 5.8e-18; ~20× those.
    assert!(worst_value < 2e-14);
    assert!(worst_x < 5e-9);
    assert!(worst_kkt < 1e-16);
}
