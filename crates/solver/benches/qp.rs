//! The per-frame muscle-force QP on real gait2392 problems (frames 38..45 of a walk, written by
//! `examples/export_qp_frames.rs`; 23 rows, 92 muscles + 32 contact-force weights). The speed
//! target: one warm-started solve in at most 10 µs on one core.
//!
//! `taskset -c 1 cargo bench -p sinew-solver --bench qp`

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use sinew_solver::qp::{ActiveSetSolver, BoxLsq, QpOptions, QpStatus};

/// One frame's problem (owned data).
struct Frame {
    c: DMatrix<f64>,
    target: Vec<f64>,
    weight: Vec<f64>,
    regularization: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Frame {
    fn view(&self) -> BoxLsq<'_> {
        BoxLsq {
            c: &self.c,
            target: &self.target,
            weight: &self.weight,
            regularization: &self.regularization,
            lower: &self.lower,
            upper: &self.upper,
        }
    }
}

/// Parses the fixture: per frame `frame m n`, m rows of C, then target, weight,
/// regularization, lower, upper (one line each; `inf` allowed).
fn frames() -> Vec<Frame> {
    let text = include_str!("data/gait2392_frames_38_45.txt");
    let numbers = |line: &str| -> Vec<f64> { line.split_whitespace().map(|t| t.parse().unwrap()).collect() };
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let mut out = Vec::new();
    while let Some(header) = lines.next() {
        let h: Vec<&str> = header.split_whitespace().collect();
        assert_eq!(h[0], "frame");
        let (m, n): (usize, usize) = (h[1].parse().unwrap(), h[2].parse().unwrap());
        let mut c = DMatrix::zeros(m, n);
        for i in 0..m {
            let row = numbers(lines.next().unwrap());
            assert_eq!(row.len(), n);
            for j in 0..n {
                c[(i, j)] = row[j];
            }
        }
        let mut next = |len: usize| {
            let v = numbers(lines.next().unwrap());
            assert_eq!(v.len(), len);
            v
        };
        let (target, weight) = (next(m), next(m));
        let (regularization, lower, upper) = (next(n), next(n), next(n));
        out.push(Frame { c, target, weight, regularization, lower, upper });
    }
    out
}

fn bench(c: &mut Criterion) {
    let frames = frames();
    assert_eq!(frames.len(), 8);
    let (m, n) = (frames[0].c.nrows(), frames[0].c.ncols());
    let warm = QpOptions::default();
    let cold = QpOptions { warm_start: false, ..QpOptions::default() };

    // Iteration counts (printed once): frames 39..45 warm-started from the previous frame, and
    // every frame cold.
    let mut s = ActiveSetSolver::new(m, n);
    s.solve(&frames[0].view(), &warm).unwrap();
    let mut warm_iters = Vec::new();
    for f in &frames[1..] {
        let sol = s.solve(&f.view(), &warm).unwrap();
        assert_eq!(sol.status, QpStatus::Optimal);
        warm_iters.push(sol.iterations);
    }
    let cold_iters: Vec<usize> =
        frames.iter().map(|f| ActiveSetSolver::new(m, n).solve(&f.view(), &cold).unwrap().iterations).collect();
    let mean = |v: &[usize]| v.iter().sum::<usize>() as f64 / v.len() as f64;
    println!(
        "active-set iterations: warm (frames 39..45) {warm_iters:?}, mean {:.2}; cold (frames 38..45) {cold_iters:?}, mean {:.2}",
        mean(&warm_iters),
        mean(&cold_iters)
    );

    let mut g = c.benchmark_group("qp");
    // Time per warm solve: frame 38 (untimed) primes the solver, then frames 39..45 are solved
    // in sequence, each warm-started from the one before.
    g.bench_function("warm_consecutive", |b| {
        let mut s = ActiveSetSolver::new(m, n);
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                s.solve(&frames[0].view(), &warm).unwrap();
                let start = Instant::now();
                for f in &frames[1..] {
                    black_box(s.solve(black_box(&f.view()), &warm).unwrap().value);
                }
                total += start.elapsed();
            }
            total / (frames.len() as u32 - 1)
        });
    });
    // One cold solve (frame 38, from the lower bounds).
    g.bench_function("cold", |b| {
        let mut s = ActiveSetSolver::new(m, n);
        b.iter(|| black_box(s.solve(black_box(&frames[0].view()), &cold).unwrap().value));
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
