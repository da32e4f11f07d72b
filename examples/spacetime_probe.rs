//! Debug aid: the spacetime objective on the embedded walk — terms, an FD check of a few
//! gradient entries, and a short optimization.
use std::path::Path;
use std::sync::Arc;

use nalgebra::DVector;
use sinew::spacetime::{Control, Iterate, Problem, SpacetimeOptions, World, optimize};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("walk", String::as_str);
    let t0: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let t1: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1.2);
    let iters: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(30);
    let mf = sinew::motion_file::embedded(name).unwrap();
    let model = Arc::new(mf.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap());
    let motion = mf.motion_for(&model, Path::new(name)).unwrap();
    let motion = sinew::spacetime::crop(&motion, t0, t1).unwrap();
    let mut opts = SpacetimeOptions::new(&model);
    opts.sample_rate = 50.0;
    opts.max_iterations = iters;
    let problem = Problem::new(model.clone(), World::default_for(&model), &motion, opts).unwrap();
    let x0 = problem.start().clone();
    let mut g = DVector::zeros(x0.len());
    let t = std::time::Instant::now();
    let terms = problem.evaluate(&x0, Some(&mut g)).unwrap();
    println!("eval+grad {:.2} ms, frames {}", t.elapsed().as_secs_f64() * 1e3, problem.n_frames());
    println!("{terms:?}");
    let plan = problem.plan();
    let touching: usize = plan.iter().map(|f| f.iter().filter(|&&b| b).count()).sum();
    println!("plan: {touching} touching point-frames of {}", plan.len() * 8);
    let mut worst: f64 = 0.0;
    let idx: Vec<usize> = (0..x0.len()).step_by(x0.len() / 25).chain([x0.len() - 1]).collect();
    for &i in &idx {
        let h = 1e-6 * (1.0 + x0[i].abs());
        let mut xp = x0.clone();
        xp[i] += h;
        let fp = problem.evaluate(&xp, None).unwrap().total;
        let mut xm = x0.clone();
        xm[i] -= h;
        let fm = problem.evaluate(&xm, None).unwrap().total;
        let fd = (fp - fm) / (2.0 * h);
        let rel = (fd - g[i]).abs() / g.amax();
        worst = worst.max(rel);
        println!("  x[{i}] analytic {:+.6e} fd {:+.6e} rel(to max) {:.2e}", g[i], fd, rel);
    }
    println!("worst {worst:.2e}");
    let mut obs = |it: &Iterate| {
        println!(
            "it {:3} total {:.4e} J {:.4e} (joints {:.3e} bal {:.3e}) eff {:.3e} track {:.3e} plant {:.3e} slide {:.3e} gnd {:.3e} lim {:.3e} |g| {:.3e} T {:.3}",
            it.iteration,
            it.terms.total,
            it.terms.j,
            it.terms.j_joints,
            it.terms.j_balance,
            it.terms.effort,
            it.terms.tracking,
            it.terms.plant,
            it.terms.slide,
            it.terms.ground,
            it.terms.limits,
            it.gradient_norm,
            it.motion.duration
        );
        Control::Continue
    };
    let sol = optimize(&problem, &x0, &mut obs).unwrap();
    println!(
        "{:?} {} after {} its {} evals {:.2} s",
        sol.status, sol.reason, sol.iterations, sol.evaluations, sol.seconds
    );
}
