//! Inverse dynamics: generalized forces of a motion (`--motion`) or of prescribed states (`--states`).

use anyhow::Result;

use crate::args::*;

/// Arguments of `sinew id`.
#[derive(clap::Args)]
pub struct IdArgs {
    /// A .osim file, a Sinew .json model, `gait2392` or `fullbody`.
    #[arg(long)]
    pub model: String,
    /// Coordinates over time (.mot/.sto); output like OpenSim's InverseDynamicsOutput.sto.
    #[arg(long, conflicts_with = "states", required_unless_present = "states")]
    pub motion: Option<PathBuf>,
    /// Prescribed states, CSV `state_id,coordinate,q,qdot,qddot` (SI); output `state_id,coordinate,tau`.
    #[arg(long)]
    pub states: Option<PathBuf>,
    /// OpenSim ExternalLoads .xml (with --motion): measured loads applied as external forces.
    #[arg(long = "external-loads", requires = "motion")]
    pub external_loads: Option<PathBuf>,
    /// External forces for --states, CSV `state_id,body,Fx,Fy,Fz,px,py,pz,Tx,Ty,Tz` (ground).
    #[arg(long = "external-forces", requires = "states")]
    pub external_forces: Option<PathBuf>,
    /// Zero-phase low-pass cutoff [Hz] (with --motion).
    #[arg(long = "lowpass-hz", value_parser = parse_lowpass, allow_hyphen_values = true)]
    pub lowpass_hz: Option<f64>,
    /// First time [s] (with --motion).
    #[arg(long, value_parser = parse_finite, allow_hyphen_values = true)]
    pub start: Option<f64>,
    /// Last time [s] (with --motion).
    #[arg(long, value_parser = parse_finite, allow_hyphen_values = true)]
    pub end: Option<f64>,
    /// Gravity in ground `gx,gy,gz` [m/s²] (default: the model's), magnitude at most 1000.
    #[arg(long, value_parser = parse_gravity, allow_hyphen_values = true)]
    pub gravity: Option<[f64; 3]>,
    /// Output file (.sto for --motion, .csv for --states).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `sinew id`.
pub fn run(args: IdArgs) -> Result<()> {
    let IdArgs { model, motion, states, external_loads, external_forces, lowpass_hz, start, end, gravity, out } = args;
    let mut inputs: Vec<&Path> = vec![Path::new(&model)];
    inputs.extend(motion.as_deref());
    inputs.extend(states.as_deref());
    inputs.extend(external_loads.as_deref());
    inputs.extend(external_forces.as_deref());
    check_outputs(&inputs, &[("--out", &out, if motion.is_some() { TABLE } else { CSV })])?;
    let model = load(&model)?;
    let g = gravity.map_or(model.gravity, nalgebra::Vector3::from);
    if let Some(path) = motion {
        let storage = sinew::io::read_storage(&path)?;
        let st = sinew::states::motion_states(&model, &storage, &path, lowpass_hz, start, end)?;
        let loads = external_loads.map(|p| sinew::io::read_external_loads(&p)).transpose()?;
        let tau = sinew::states::inverse_dynamics(&model, &st, loads.as_ref(), &g)?;
        sinew::io::write_storage(&sinew::states::generalized_forces_storage(&model, &st.time, &tau), &out)?;
        eprintln!(
            "{} frames, {:.3} .. {:.3} s -> {}",
            st.time.len(),
            st.time[0],
            st.time[st.time.len() - 1],
            out.display()
        );
    } else if let Some(path) = states {
        let csv = sinew::output::tables::id_states_csv(&model, &path, external_forces.as_deref(), &g)?;
        write_atomic(&out, csv.as_bytes())?;
    }
    Ok(())
}
