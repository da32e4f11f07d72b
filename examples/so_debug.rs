//! Debug one static-optimization frame. `cargo run --example so_debug -- MODEL MOTION T`
fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let model = sinew::load_model(&a[1])?.compile()?;
    let path = std::path::PathBuf::from(&a[2]);
    let t: f64 = a[3].parse()?;
    let motion = sinew::io::read_storage(&path)?;
    let st = sinew::pipeline::motion_states(&model, &motion, &path, None, Some(t), Some(t + 0.0015))?;
    let mut d = sinew::model::Data::new(&model);
    sinew::model::muscle_capacity(&model, &mut d, &st.q[0], &st.v[0], None);
    let knee = model.coordinate_id("knee_angle_r").unwrap().index();
    println!("t {} knee q {:.3} v {:.3} a {:.3}", st.time[0], st.q[0][knee], st.v[0][knee], st.a[0][knee]);
    for (m, mus) in model.muscles().iter().enumerate() {
        let r = d.moment_arm[(knee, m)];
        if r.abs() > 1e-9 {
            let c = d.capacity[m];
            println!(
                "{:<12} r {:+.4} L {:.4} v {:+.3} lnorm {:.3} vnorm {:+.3} fmin {:8.1} fmax {:8.1}",
                mus.name,
                r,
                d.mt_length[m],
                d.mt_speed[m],
                c.norm_fiber_length,
                c.norm_fiber_velocity,
                c.f_min,
                c.f_max
            );
        }
    }
    Ok(())
}
