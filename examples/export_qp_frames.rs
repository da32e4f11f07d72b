//! Writes the QPs of a few consecutive frames of the generic gait2392 on OpenSim's SO
//! kinematics (ground reactions chosen by the problem) as a text fixture for the solver's own
//! benchmark: `cargo run --release --example export_qp_frames -- OUT.txt FIRST COUNT`.
//!
//! Format per frame: a line `frame m n`, then m lines of C (n values), then one line each of
//! target, weight, regularization, lower, upper (`inf` allowed).
use std::fmt::Write as _;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let first: usize = args[2].parse().unwrap();
    let count: usize = args[3].parse().unwrap();
    let model = sinew::gait2392().compile().unwrap();
    let t = sinew::io::table::read_csv(std::path::Path::new("tests/golden/golden_so_kinematics.csv")).unwrap();
    let st = sinew::pipeline::states_from_long_table(&model, &t, "frame", "time").unwrap();
    let (q, v, a) = (&st.q, &st.v, &st.a);
    let mut options = sinew::static_opt::SoOptions::new(&model);
    options.thresholds = sinew::dynamics::ContactThresholds { max_height: 0.06, max_speed: 1.6 };
    let mut so = sinew::static_opt::StaticOptimization::new(&model, options, None);
    let mut s = String::new();
    for f in first..first + count {
        so.assemble_frame(&model, &q[f], &v[f], &a[f], &[]);
        let p = so.snapshot();
        let (m, n) = (p.c.nrows(), p.c.ncols());
        let _ = writeln!(s, "frame {m} {n}");
        for i in 0..m {
            let row: Vec<String> = (0..n).map(|j| format!("{}", p.c[(i, j)])).collect();
            let _ = writeln!(s, "{}", row.join(" "));
        }
        for vec in [&p.target, &p.weight, &p.regularization, &p.lower, &p.upper] {
            let row: Vec<String> = vec.iter().map(|x| format!("{x}")).collect();
            let _ = writeln!(s, "{}", row.join(" "));
        }
    }
    std::fs::write(&args[1], s).unwrap();
}
