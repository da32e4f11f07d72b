//! Balance per frame: zero moment point, centre of mass, touching contact points, tau_plus.

use anyhow::Result;

use crate::args::*;

/// Arguments of `sinew balance`.
#[derive(clap::Args)]
pub struct BalanceArgs {
    #[command(flatten)]
    pub motion: MotionArgs,
    /// Contact: largest height of a touching point [m].
    #[arg(long = "contact-height", default_value_t = 0.06, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub contact_height: f64,
    /// Contact: largest speed of a touching point [m/s] (raise it for treadmill walking).
    #[arg(long = "contact-speed", default_value_t = 0.5, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub contact_speed: f64,
    /// Output CSV.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `sinew balance`.
pub fn run(args: BalanceArgs) -> Result<()> {
    let BalanceArgs { motion, contact_height, contact_speed, out } = args;
    check_outputs(&[&motion.motion, Path::new(&motion.model)], &[("--out", &out, CSV)])?;
    let model = load(&motion.model)?;
    let g = motion.gravity.map_or(model.gravity, nalgebra::Vector3::from);
    let storage = sinew::io::read_storage(&motion.motion)?;
    let st =
        sinew::states::motion_states(&model, &storage, &motion.motion, motion.lowpass_hz, motion.start, motion.end)?;
    let thresholds =
        sinew::dynamics::ContactThresholds { max_height: contact_height, max_speed: contact_speed, belt: [0.0; 3] };
    anyhow::ensure!(!model.contact_points().is_empty(), "model `{}` has no contact points", model.name());
    let frames = sinew::states::balance_over_motion(&model, &st, &g, &thresholds);
    write_atomic(&out, sinew::output::tables::balance_csv(&model, &frames).as_bytes())?;
    let supported = frames.iter().filter(|f| f.balance.supported).count();
    eprintln!("{} frames, {supported} supported by the feet -> {}", frames.len(), out.display());
    Ok(())
}
