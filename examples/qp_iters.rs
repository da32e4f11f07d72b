//! Prints QP iterations and active-set sizes for consecutive SO frames (debug aid).
fn main() {
    let model = sinew::gait2392().compile().unwrap();
    let t = sinew::io::table::read_csv(std::path::Path::new("tests/golden/golden_so_kinematics.csv")).unwrap();
    let mut q = vec![model.default_q().iter().copied().collect::<Vec<f64>>(); 151];
    let mut v = vec![vec![0.0; model.nv()]; 151];
    let mut a = vec![vec![0.0; model.nv()]; 151];
    for (r, row) in t.rows.iter().enumerate() {
        let f: usize = row[0].parse().unwrap();
        let c = model.coordinate_id(&row[2]).unwrap().index();
        q[f][c] = t.number(r, 3).unwrap();
        v[f][c] = t.number(r, 4).unwrap();
        a[f][c] = t.number(r, 5).unwrap();
    }
    let mut options = sinew::static_opt::SoOptions::new(&model);
    options.thresholds = sinew::dynamics::ContactThresholds { max_height: 0.06, max_speed: 1.6 };
    let mut so = sinew::static_opt::StaticOptimization::new(&model, options, None);
    let mut out = sinew::static_opt::FrameOutput::new(&model);
    for f in 30..50 {
        so.solve_frame(&model, &q[f], &v[f], &a[f], &[], &mut out).unwrap();
        let p = so.snapshot();
        let mut s = sinew::solver::qp::ActiveSetSolver::new(p.c.nrows(), p.c.ncols());
        let sol = s.solve(&p.view(), &Default::default()).unwrap();
        let free = sol.bounds.iter().filter(|b| **b == sinew::solver::qp::BoundState::Free).count();
        println!("frame {f}: warm iterations {}, cold {}, free {free}", out.iterations, sol.iterations);
    }
}
