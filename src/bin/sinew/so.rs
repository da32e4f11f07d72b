//! Static optimization: muscle forces, activations and residuals per frame.

use anyhow::Result;

use crate::args::*;

/// Arguments of `sinew so`.
#[derive(clap::Args)]
pub struct SoArgs {
    #[command(flatten)]
    pub motion: MotionArgs,
    /// OpenSim ExternalLoads .xml: measured ground reactions (otherwise the problem chooses them).
    #[arg(long = "external-loads")]
    pub external_loads: Option<PathBuf>,
    /// Strength multiplier on the active part of a group or muscle, `GROUP=FACTOR` (repeatable).
    #[arg(long = "strength", value_parser = parse_strength)]
    pub strength: Vec<(String, f64)>,
    /// Which contact points may push when the problem chooses the ground reactions.
    #[command(flatten)]
    pub contact: ContactArgs,
    /// Effort weight on Σ (f/(s F0))² (s: strength multiplier).
    #[arg(long = "effort-weight", default_value_t = 1.0, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub effort_weight: f64,
    /// Solve every N-th frame of the motion (OpenSim's step_interval; the subject01 setup uses 10).
    #[arg(long = "step-interval", default_value_t = 1, value_parser = parse_step_interval, allow_hyphen_values = true)]
    pub step_interval: usize,
    /// Include passive fiber forces in the muscle bounds (the paper's rigid-tendon model).
    #[arg(long = "passive-forces")]
    pub passive_forces: bool,
    /// Output muscle forces (.sto).
    #[arg(long = "out-forces")]
    pub out_forces: PathBuf,
    /// Output activations (.sto).
    #[arg(long = "out-activations")]
    pub out_activations: PathBuf,
    /// Output residuals per coordinate (.sto): tau_ext on joints, r_root on the root.
    #[arg(long = "out-residuals")]
    pub out_residuals: Option<PathBuf>,
    /// Output the chosen ground reactions in OpenSim's GRF layout (.mot).
    #[arg(long = "out-grf")]
    pub out_grf: Option<PathBuf>,
}

/// Runs `sinew so`.
pub fn run(args: SoArgs) -> Result<()> {
    let SoArgs {
        motion,
        external_loads,
        strength,
        contact,
        effort_weight,
        step_interval,
        passive_forces,
        out_forces,
        out_activations,
        out_residuals,
        out_grf,
    } = args;
    let mut inputs: Vec<&Path> = vec![&motion.motion, Path::new(&motion.model)];
    inputs.extend(external_loads.as_deref());
    let mut outputs: Vec<(&str, &Path, &[&str])> =
        vec![("--out-forces", &out_forces, TABLE), ("--out-activations", &out_activations, TABLE)];
    if let Some(p) = &out_residuals {
        outputs.push(("--out-residuals", p, TABLE));
    }
    if let Some(p) = &out_grf {
        outputs.push(("--out-grf", p, TABLE));
    }
    check_outputs(&inputs, &outputs)?;
    let settings = contact.settings(motion.gravity)?;
    let model = load(&motion.model)?;
    let storage = sinew::io::read_storage(&motion.motion)?;
    let st =
        sinew::states::motion_states(&model, &storage, &motion.motion, motion.lowpass_hz, motion.start, motion.end)?
            .every(step_interval);
    let loads = external_loads.map(|p| sinew::io::read_external_loads(&p)).transpose()?;
    let mut factors = sinew::model::Strength::full(&model);
    for (name, f) in &strength {
        factors.scale_named(&model, name, *f)?;
    }
    let mut options = sinew::frame::FrameOptions::new(&model);
    options.gravity = motion.gravity.map_or(model.gravity, nalgebra::Vector3::from);
    if loads.is_none() {
        // The problem chooses the ground reactions: plan the contacts (the belt resolved),
        // and say where the data give no stance where the dynamics need one.
        let plan = sinew::contact_plan::plan_contacts_states(&model, &st, &settings);
        report_contacts(&plan, settings.treadmill, &motion.motion.display().to_string(), 0.0);
        options.thresholds = plan.thresholds;
    }
    options.effort_weight = effort_weight;
    options.passive_forces = passive_forces;
    let run = sinew::static_opt::static_optimization(&model, &st, loads.as_ref(), options, Some(factors.factors()))?;
    let outputs = sinew::output::tables::so_storages(&model, &run);
    sinew::io::write_storage(&outputs.forces, &out_forces)?;
    sinew::io::write_storage(&outputs.activations, &out_activations)?;
    if let Some(p) = out_residuals {
        sinew::io::write_storage(&outputs.residuals, &p)?;
    }
    if let Some(p) = out_grf {
        sinew::io::write_storage(&outputs.grf, &p)?;
    }
    print!("{}", sinew::output::tables::so_summary(&model, &run));
    Ok(())
}
