//! Prints the lowest height and the speed at that moment of every contact point over a motion.
//! `cargo run --example contact_heights -- MODEL MOTION.mot`
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let model = sinew::load_model(&args[1])?.compile()?;
    let path = std::path::PathBuf::from(&args[2]);
    let motion = sinew::io::read_storage(&path)?;
    let st = sinew::pipeline::motion_states(&model, &motion, &path, Some(6.0), None, None)?;
    let mut kin = sinew::model::Data::new(&model);
    let mut cs = Vec::new();
    let mut low = vec![(f64::INFINITY, 0.0, 0.0); model.contact_points().len()];
    for (q, v) in st.q.iter().zip(&st.v) {
        sinew::model::forward_kinematics(&model, &mut kin, q);
        sinew::dynamics::contact::contact_states(&model, &kin, v, &Default::default(), &mut cs);
        for (k, c) in cs.iter().enumerate() {
            if c.position.y < low[k].0 {
                low[k] = (c.position.y, c.velocity.norm(), c.position.x);
            }
        }
    }
    for (p, (h, s, x)) in model.contact_points().iter().zip(low) {
        println!("{:<8} lowest {h:.4} m, speed there {s:.3} m/s, x {x:.3}", p.name);
    }
    Ok(())
}
