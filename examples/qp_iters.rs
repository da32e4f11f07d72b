//! Prints QP iterations and active-set sizes for consecutive SO frames (debug aid).
fn main() {
    let model = sinew::gait2392().compile().unwrap();
    let t = sinew::io::table::read_csv(std::path::Path::new("tests/golden/golden_so_kinematics.csv")).unwrap();
    let st = sinew::pipeline::states_from_long_table(&model, &t, "frame", "time").unwrap();
    let (q, v, a) = (&st.q, &st.v, &st.a);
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
