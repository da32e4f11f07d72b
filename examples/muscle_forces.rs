//! Muscle forces of an OpenSim motion by static optimization, as a `.sto` per quantity.
//!
//!     cargo run --release --example muscle_forces -- MODEL.osim IK.mot OUT_DIR
//!
//! Without arguments it runs on the embedded gait2392 and the first second of the embedded
//! walk. The ground reaction is chosen by the problem (no force plates); the residuals say
//! what the muscles and the ground could not produce.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (model, states, out) = if let [osim, mot, out] = args.as_slice() {
        let model = sinew::load_model(osim)?.compile()?;
        let path = std::path::Path::new(mot);
        let states =
            sinew::states::motion_states(&model, &sinew::io::read_storage(path)?, path, Some(6.0), None, None)?;
        (model, states, std::path::PathBuf::from(out))
    } else {
        let base = sinew::gait2392();
        let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default())?;
        let states = sinew::states::states_of_motion(&walk.motion, 0.0, 1.0, 100.0);
        (walk.spec.compile()?, states, std::env::temp_dir().join("sinew-muscle-forces"))
    };
    let options = sinew::frame::FrameOptions::new(&model);
    let run = sinew::static_opt::static_optimization(&model, &states, None, options, None)?;
    print!("{}", sinew::output::tables::so_summary(&model, &run));
    std::fs::create_dir_all(&out)?;
    let tables = sinew::output::tables::so_storages(&model, &run);
    sinew::io::write_storage(&tables.forces, &out.join("forces.sto"))?;
    sinew::io::write_storage(&tables.activations, &out.join("activations.sto"))?;
    sinew::io::write_storage(&tables.residuals, &out.join("residuals.sto"))?;
    println!("-> {}", out.display());
    Ok(())
}
