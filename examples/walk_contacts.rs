//! Heights and speeds of the contact points over the embedded walk (debug aid).
fn main() {
    let file = sinew::motion_file::embedded("walk").unwrap();
    let model = file.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap();
    let m = file.motion_for(&model, std::path::Path::new("walk")).unwrap();
    let nc = model.nq();
    let mut kin = sinew::model::Data::new(&model);
    let mut cs = Vec::new();
    let (mut q, mut v, mut a) = (vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]);
    for k in (0..343).step_by(12) {
        let t = k as f64 / 120.0;
        m.eval(t, &mut q, &mut v, &mut a);
        sinew::model::forward_kinematics(&model, &mut kin, &q);
        sinew::dynamics::contact::contact_states(&model, &kin, &v, &Default::default(), &mut cs);
        let row: Vec<String> = cs.iter().map(|c| format!("{:.3}/{:.2}", c.position.y, c.velocity.norm())).collect();
        println!("t {t:.2}: {}", row.join(" "));
    }
}
