//! The `sinew` command-line program.

// ImportError carries file, line and element context; errors are cold.
#![allow(clippy::result_large_err)]

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

/// Sinew: physiologically based motion editing with a musculoskeletal model.
#[derive(Parser)]
#[command(name = "sinew", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Model inspection and conversion.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// Musculotendon lengths and moment arms (and body poses) at given poses.
    Kinematics {
        /// A .osim file, a Sinew .json model, or `gait2392`.
        #[arg(long)]
        model: String,
        /// CSV `pose_id,<coordinate names...>` in SI units (rad, m); missing coordinates take defaults.
        #[arg(long)]
        poses: PathBuf,
        /// Output CSV `pose_id,muscle,quantity,coordinate,value`.
        #[arg(long)]
        out: PathBuf,
        /// Optional output CSV of body poses in ground.
        #[arg(long)]
        bodies: Option<PathBuf>,
    },
    /// Inverse dynamics: generalized forces of a motion (`--motion`) or of prescribed states (`--states`).
    Id {
        /// A .osim file, a Sinew .json model, or `gait2392`.
        #[arg(long)]
        model: String,
        /// Coordinates over time (.mot/.sto); output like OpenSim's InverseDynamicsOutput.sto.
        #[arg(long, conflicts_with = "states", required_unless_present = "states")]
        motion: Option<PathBuf>,
        /// Prescribed states, CSV `state_id,coordinate,q,qdot,qddot` (SI); output `state_id,coordinate,tau`.
        #[arg(long)]
        states: Option<PathBuf>,
        /// OpenSim ExternalLoads .xml (with --motion): measured loads applied as external forces.
        #[arg(long = "external-loads", requires = "motion")]
        external_loads: Option<PathBuf>,
        /// External forces for --states, CSV `state_id,body,Fx,Fy,Fz,px,py,pz,Tx,Ty,Tz` (ground).
        #[arg(long = "external-forces", requires = "states")]
        external_forces: Option<PathBuf>,
        /// Zero-phase low-pass cutoff [Hz] (with --motion).
        #[arg(long = "lowpass-hz")]
        lowpass_hz: Option<f64>,
        /// First time [s] (with --motion).
        #[arg(long)]
        start: Option<f64>,
        /// Last time [s] (with --motion).
        #[arg(long)]
        end: Option<f64>,
        /// Gravity in ground `gx,gy,gz` [m/s²] (default: the model's).
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        gravity: Option<[f64; 3]>,
        /// Output file (.sto for --motion, .csv for --states).
        #[arg(long)]
        out: PathBuf,
    },
    /// Static optimization: muscle forces, activations and residuals per frame.
    So {
        #[command(flatten)]
        motion: MotionArgs,
        /// OpenSim ExternalLoads .xml: measured ground reactions (otherwise the problem chooses them).
        #[arg(long = "external-loads")]
        external_loads: Option<PathBuf>,
        /// Strength multiplier on the active part of a group or muscle, `GROUP=FACTOR` (repeatable).
        #[arg(long = "strength", value_parser = parse_strength)]
        strength: Vec<(String, f64)>,
        /// Contact: largest height of a touching point [m].
        #[arg(long = "contact-height", default_value_t = 0.06)]
        contact_height: f64,
        /// Contact: largest speed of a touching point [m/s] (raise it for treadmill walking).
        #[arg(long = "contact-speed", default_value_t = 0.5)]
        contact_speed: f64,
        /// Effort weight on Σ (f/F0)².
        #[arg(long = "effort-weight", default_value_t = 1.0)]
        effort_weight: f64,
        /// Solve every N-th frame of the motion (OpenSim's step_interval; the subject01 setup uses 10).
        #[arg(long = "step-interval", default_value_t = 1)]
        step_interval: usize,
        /// Include passive fiber forces in the muscle bounds (the paper's rigid-tendon model).
        #[arg(long = "passive-forces")]
        passive_forces: bool,
        /// Output muscle forces (.sto).
        #[arg(long = "out-forces")]
        out_forces: PathBuf,
        /// Output activations (.sto).
        #[arg(long = "out-activations")]
        out_activations: PathBuf,
        /// Output residuals per coordinate (.sto): tau_ext on joints, r_root on the root.
        #[arg(long = "out-residuals")]
        out_residuals: Option<PathBuf>,
        /// Output the chosen ground reactions in OpenSim's GRF layout (.mot).
        #[arg(long = "out-grf")]
        out_grf: Option<PathBuf>,
    },
    /// Import a BVH clip onto the model (scaled to the skeleton, fitted by inverse kinematics).
    Import {
        /// The BVH file (CMU/cgspeed layout by default).
        bvh: PathBuf,
        /// A .osim file, a Sinew .json model, or `gait2392`.
        #[arg(long, default_value = "gait2392")]
        model: String,
        /// Output: `.mot` (OpenSim, degrees) or `.json` (Sinew's motion format, B-spline).
        #[arg(long)]
        out: PathBuf,
        /// Optional JSON report of the fit (RMS joint-centre errors, scale factors).
        #[arg(long)]
        report: Option<PathBuf>,
        /// Metres per BVH unit (CMU: 0.056444).
        #[arg(long = "unit-scale", default_value_t = 0.0254 / 0.45)]
        unit_scale: f64,
        /// The file's up axis `x,y,z` (CMU: 0,1,0).
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,1,0")]
        up: [f64; 3],
        /// The file's forward axis `x,y,z`, the way the subject faces in the calibration frame (CMU: 0,0,1).
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,0,1")]
        forward: [f64; 3],
        /// First motion frame (CMU: 1, skipping the T-pose of frame 0, which calibrates).
        #[arg(long = "first-frame", default_value_t = 1)]
        first_frame: usize,
        /// Knot spacing of the spline fit for `.json` output [s].
        #[arg(long, default_value_t = 0.02)]
        spacing: f64,
    },
    /// Export a Sinew motion (`.json`, or an embedded one: walk, kick_front, kick_side) as `.mot`,
    /// `.glb` (glTF binary with the bodies as animated boxes), or `.bvh` on the original clip's
    /// skeleton (`--bvh`).
    Export {
        /// The motion.
        motion: String,
        /// Output `.mot` (coordinates in degrees), `.glb` or `.bvh`.
        #[arg(long)]
        out: PathBuf,
        /// For `.bvh` output: the clip the motion was imported from (its rig carries the edit).
        #[arg(long)]
        bvh: Option<PathBuf>,
        /// Sampling rate [Hz] (default: the source's).
        #[arg(long)]
        rate: Option<f64>,
    },
    /// Transform a motion: the nearest motion the changed body (or world) can perform
    /// (first pass: the capture made feasible for the default body; second pass: the conditions).
    Transform {
        /// The motion: `walk`, `kick_front`, `kick_side` (embedded), a Sinew motion `.json`, an
        /// OpenSim `.mot`/`.sto` (coordinates of MODEL, low-passed at 6 Hz) or a CMU `.bvh` clip
        /// (imported onto MODEL first).
        #[arg(long)]
        motion: String,
        /// The base model (`gait2392`, a .osim or Sinew .json). A Sinew motion's scale set is
        /// applied to it; a `.mot` must be of this model.
        #[arg(long, default_value = "gait2392")]
        model: String,
        /// Conditions from a JSON file (as saved in a report or by the viewer); flags below add to it.
        #[arg(long)]
        conditions: Option<PathBuf>,
        /// Strength multiplier on the active part of a group or muscle, `GROUP=FACTOR` (repeatable).
        #[arg(long = "strength", value_parser = parse_strength)]
        strength: Vec<(String, f64)>,
        /// Gravity tilted by DEG about the lateral axis (positive: uphill), within ±90.
        #[arg(long = "gravity-tilt", allow_hyphen_values = true)]
        gravity_tilt: Option<f64>,
        /// Elastic band `body=calcn_r,anchor=X:Y:Z,k=N_PER_M[,at=X:Y:Z][,rest=M]` (repeatable; anchor in ground, `at` in the body).
        #[arg(long = "band", value_parser = parse_band)]
        band: Vec<sinew::dynamics::ElasticBand>,
        /// Body height factor (uniform scaling).
        #[arg(long = "scale-height")]
        scale_height: Option<f64>,
        /// Body mass [kg].
        #[arg(long)]
        mass: Option<f64>,
        /// Repetitions (fatigue between them).
        #[arg(long)]
        repetitions: Option<usize>,
        /// Rest between repetitions [s].
        #[arg(long, default_value_t = 1.0)]
        rest: f64,
        /// Fatigue model: `3cc` (three-compartment) or `ph` (the paper's, reconstructed).
        #[arg(long = "fatigue-model", default_value = "3cc", value_parser = ["3cc", "ph", "pH"])]
        fatigue_model: String,
        /// Fatigability factor (1 = calibrated endurance parameters).
        #[arg(long, default_value_t = 1.0)]
        fatigability: f64,
        /// Only the part `T0,T1` of the motion [s].
        #[arg(long, value_parser = parse_window)]
        window: Option<(f64, f64)>,
        /// Objective sample rate [Hz].
        #[arg(long, default_value_t = 60.0)]
        rate: f64,
        /// L-BFGS iterations per pass.
        #[arg(long, default_value_t = 400)]
        iterations: usize,
        /// Weight of the tracking term [N²·m² per rad²] (lower: the motion may change more).
        #[arg(long = "tracking-weight")]
        tracking_weight: Option<f64>,
        /// Balance term of J: `root` (the wrench the chosen ground reaction cannot supply) or
        /// `zmp` (the paper's τ₊ of the ZMP against the support polygon, no chosen ground reaction).
        #[arg(long, default_value = "root", value_parser = ["root", "zmp"])]
        balance: String,
        /// Output `.mot`, `.glb`, `.json` (Sinew motion) or `.bvh` (needs --bvh).
        #[arg(long)]
        out: PathBuf,
        /// For `.bvh` output: the clip the motion was imported from.
        #[arg(long)]
        bvh: Option<PathBuf>,
        /// JSON report: conditions, J and every term before and after each pass, iterations, time, signatures.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Run one of the paper's experiments on the embedded assets: motions, summary.json, plot.png.
    Demo {
        /// fatigue-kick, band-kick, limp, uphill, resize or training.
        #[arg(value_parser = ["fatigue-kick", "band-kick", "limp", "uphill", "resize", "training"])]
        experiment: String,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Repetitions for the fatigue experiments.
        #[arg(long, default_value_t = 50)]
        repetitions: usize,
        /// Fatigability factor for the fatigue experiments (1 = calibrated).
        #[arg(long, default_value_t = 10.0)]
        fatigability: f64,
        /// Objective sample rate [Hz].
        #[arg(long, default_value_t = 60.0)]
        rate: f64,
        /// L-BFGS iterations per pass.
        #[arg(long, default_value_t = 400)]
        iterations: usize,
    },
    /// Balance per frame: zero moment point, centre of mass, touching contact points, tau_plus.
    Balance {
        #[command(flatten)]
        motion: MotionArgs,
        /// Contact: largest height of a touching point [m].
        #[arg(long = "contact-height", default_value_t = 0.06)]
        contact_height: f64,
        /// Contact: largest speed of a touching point [m/s] (raise it for treadmill walking).
        #[arg(long = "contact-speed", default_value_t = 0.5)]
        contact_speed: f64,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Arguments shared by the commands that read a motion.
#[derive(clap::Args)]
struct MotionArgs {
    /// A .osim file, a Sinew .json model, or `gait2392`.
    #[arg(long)]
    model: String,
    /// Coordinates over time (.mot/.sto: one column per coordinate).
    #[arg(long)]
    motion: PathBuf,
    /// Zero-phase low-pass cutoff for the coordinates [Hz] (OpenSim's ID tool uses 6).
    #[arg(long = "lowpass-hz")]
    lowpass_hz: Option<f64>,
    /// First time [s] (default: the motion's start).
    #[arg(long)]
    start: Option<f64>,
    /// Last time [s] (default: the motion's end).
    #[arg(long)]
    end: Option<f64>,
    /// Gravity in ground, `gx,gy,gz` [m/s²] (default: the model's).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    gravity: Option<[f64; 3]>,
}

fn parse_strength(s: &str) -> Result<(String, f64), String> {
    let (name, factor) = s.split_once('=').ok_or_else(|| format!("expected GROUP=FACTOR, got `{s}`"))?;
    let f: f64 = factor.trim().parse().map_err(|e| format!("`{factor}`: {e}"))?;
    if !(f.is_finite() && f >= 0.0) {
        return Err(format!("strength factor must be a finite number >= 0, got {f}"));
    }
    Ok((name.trim().to_owned(), f))
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> =
        s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("`{x}`: {e}"))).collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("expected three finite numbers gx,gy,gz, got `{s}`")),
    }
}

fn parse_window(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected T0,T1, got `{s}`"))?;
    let a: f64 = a.trim().parse().map_err(|e| format!("`{a}`: {e}"))?;
    let b: f64 = b.trim().parse().map_err(|e| format!("`{b}`: {e}"))?;
    if !(a.is_finite() && b.is_finite() && a >= 0.0 && b > a) {
        return Err(format!("window needs 0 <= T0 < T1, got {a},{b}"));
    }
    Ok((a, b))
}

fn parse_band(s: &str) -> Result<sinew::dynamics::ElasticBand, String> {
    let mut band = sinew::dynamics::ElasticBand {
        body: String::new(),
        attachment: [0.0; 3],
        anchor: [0.0; 3],
        stiffness: -1.0,
        rest_length: 0.0,
    };
    let mut anchor = false;
    let triple = |v: &str| -> Result<[f64; 3], String> { parse_vec3(&v.replace(':', ",")) };
    for part in s.split(',') {
        let (k, v) = part.split_once('=').ok_or_else(|| format!("`{part}`: expected KEY=VALUE in `{s}`"))?;
        match k.trim() {
            "body" => band.body = v.trim().to_owned(),
            "anchor" => {
                band.anchor = triple(v)?;
                anchor = true;
            }
            "at" => band.attachment = triple(v)?,
            "k" => band.stiffness = v.trim().parse().map_err(|e| format!("k `{v}`: {e}"))?,
            "rest" => band.rest_length = v.trim().parse().map_err(|e| format!("rest `{v}`: {e}"))?,
            other => return Err(format!("unknown band key `{other}` (body, anchor, at, k, rest)")),
        }
    }
    if band.body.is_empty() || !anchor || band.stiffness < 0.0 {
        return Err(format!("a band needs body=…, anchor=X:Y:Z and k=…, got `{s}`"));
    }
    Ok(band)
}

/// A motion and the model spec it belongs to: a Sinew motion (embedded name or `.json`, on its
/// scaled model), a `.mot`/`.sto` of `base`, or a CMU `.bvh` imported onto `base`.
fn load_motion(
    motion: &str,
    base: &str,
) -> Result<(sinew::motion_file::MotionFile, sinew::model::ModelSpec, sinew::solver::motion::Motion)> {
    let path = std::path::Path::new(motion);
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let base_spec = sinew::load_model(base).with_context(|| format!("loading model `{base}`"))?;
    let fit = sinew::solver::motion::FitOptions { spacing: 0.02, smoothing: 1e-4 };
    let from_samples = |spec: &sinew::model::ModelSpec, time: &[f64], q: &[Vec<f64>], scale| -> Result<_> {
        let model = spec.compile()?;
        let t0 = time[0];
        let time: Vec<f64> = time.iter().map(|t| t - t0).collect();
        let (mut file, m) = sinew::motion_file::MotionFile::from_samples(&model, &time, q, &fit)?;
        file.name = path.file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        file.source = motion.to_owned();
        file.model = base.to_owned();
        file.scale = scale;
        Ok((file, spec.clone(), m))
    };
    match ext {
        "mot" | "sto" => {
            let model = base_spec.compile()?;
            let storage = sinew::io::read_storage(path)?;
            let st = sinew::pipeline::motion_states(&model, &storage, path, Some(6.0), None, None)?;
            from_samples(&base_spec, &st.time, &st.q, sinew::model::ScaleSet::uniform(1.0, None))
        }
        "bvh" => {
            let clip = sinew::io::bvh::read_bvh(path)?;
            let imp = sinew::mocap::import_bvh(&clip, &base_spec, &sinew::mocap::BvhImportOptions::cmu())?;
            from_samples(&imp.model, &imp.time, &imp.q, imp.scale.clone())
        }
        _ => {
            let file = match sinew::motion_file::embedded(motion) {
                Some(f) => f,
                None => sinew::motion_file::MotionFile::read(path)?,
            };
            let spec = file.scaled_model(&base_spec)?;
            let model = spec.compile()?;
            let m = file.motion_for(&model, path)?;
            Ok((file, spec, m))
        }
    }
}

fn progress_bar(passes: usize) -> indicatif::ProgressBar {
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::new(passes as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} passes {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Bodies, coordinates, muscles, groups and mass of a model.
    Info {
        /// A .osim file, a Sinew .json model, or `gait2392`.
        model: String,
    },
    /// Convert a model (e.g. an .osim) into Sinew's own JSON format.
    Convert {
        /// A .osim file, a Sinew .json model, or `gait2392`.
        model: String,
        /// Output .json file.
        #[arg(long)]
        out: PathBuf,
    },
}

fn load(name: &str) -> Result<sinew::model::Model> {
    let spec = sinew::load_model(name).with_context(|| format!("loading model `{name}`"))?;
    spec.compile().with_context(|| format!("compiling model `{name}`"))
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Model { command: ModelCommand::Info { model } } => {
            print!("{}", sinew::report::model_info(&load(&model)?));
        }
        Command::Model { command: ModelCommand::Convert { model, out } } => {
            let spec = if std::path::Path::new(&model).extension().is_some_and(|e| e == "osim") {
                let import = sinew::io::read_osim(std::path::Path::new(&model))?;
                for note in &import.notes {
                    eprintln!("note: {note}");
                }
                import.spec
            } else {
                sinew::load_model(&model)?
            };
            sinew::io::write_model_json(&spec, &out)?;
            eprintln!("wrote {}", out.display());
        }
        Command::Kinematics { model, poses, out, bodies } => {
            let model = load(&model)?;
            let table = sinew::io::table::read_csv(&poses)?;
            let poses = sinew::report::read_poses(&model, &table)?;
            let (csv, body_csv) = sinew::report::kinematics_csv(&model, &poses, bodies.is_some());
            std::fs::write(&out, csv).with_context(|| format!("writing {}", out.display()))?;
            if let (Some(path), Some(text)) = (bodies, body_csv) {
                std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            }
        }
        Command::Id {
            model,
            motion,
            states,
            external_loads,
            external_forces,
            lowpass_hz,
            start,
            end,
            gravity,
            out,
        } => {
            let model = load(&model)?;
            let g = gravity.map_or(model.gravity, nalgebra::Vector3::from);
            if let Some(path) = motion {
                let storage = sinew::io::read_storage(&path)?;
                let st = sinew::pipeline::motion_states(&model, &storage, &path, lowpass_hz, start, end)?;
                let loads = external_loads.map(|p| sinew::io::read_external_loads(&p)).transpose()?;
                let tau = sinew::pipeline::inverse_dynamics(&model, &st, loads.as_ref(), &g)?;
                sinew::io::write_storage(&sinew::pipeline::generalized_forces_storage(&model, &st.time, &tau), &out)?;
                eprintln!(
                    "{} frames, {:.3} .. {:.3} s -> {}",
                    st.time.len(),
                    st.time[0],
                    st.time[st.time.len() - 1],
                    out.display()
                );
            } else if let Some(path) = states {
                let csv = sinew::report::id_states_csv(&model, &path, external_forces.as_deref(), &g)?;
                std::fs::write(&out, csv).with_context(|| format!("writing {}", out.display()))?;
            }
        }
        Command::So {
            motion,
            external_loads,
            strength,
            contact_height,
            contact_speed,
            effort_weight,
            step_interval,
            passive_forces,
            out_forces,
            out_activations,
            out_residuals,
            out_grf,
        } => {
            let model = load(&motion.model)?;
            let storage = sinew::io::read_storage(&motion.motion)?;
            let st = sinew::pipeline::motion_states(
                &model,
                &storage,
                &motion.motion,
                motion.lowpass_hz,
                motion.start,
                motion.end,
            )?
            .every(step_interval);
            let loads = external_loads.map(|p| sinew::io::read_external_loads(&p)).transpose()?;
            let mut factors = sinew::model::Strength::full(&model);
            for (name, f) in &strength {
                factors.scale_named(&model, name, *f)?;
            }
            let mut options = sinew::static_opt::SoOptions::new(&model);
            options.gravity = motion.gravity.map_or(model.gravity, nalgebra::Vector3::from);
            options.thresholds =
                sinew::dynamics::ContactThresholds { max_height: contact_height, max_speed: contact_speed };
            options.effort_weight = effort_weight;
            options.passive_forces = passive_forces;
            let run =
                sinew::static_opt::static_optimization(&model, &st, loads.as_ref(), options, Some(factors.factors()))?;
            let outputs = sinew::report::so_storages(&model, &run);
            sinew::io::write_storage(&outputs.forces, &out_forces)?;
            sinew::io::write_storage(&outputs.activations, &out_activations)?;
            if let Some(p) = out_residuals {
                sinew::io::write_storage(&outputs.residuals, &p)?;
            }
            if let Some(p) = out_grf {
                sinew::io::write_storage(&outputs.grf, &p)?;
            }
            print!("{}", sinew::report::so_summary(&model, &run));
        }
        Command::Import { bvh, model, out, report, unit_scale, up, forward, first_frame, spacing } => {
            let base = sinew::load_model(&model)?;
            let clip = sinew::io::bvh::read_bvh(&bvh)?;
            let mut options = sinew::mocap::BvhImportOptions::cmu();
            options.scale = unit_scale;
            options.first_frame = first_frame;
            options.up = up;
            options.forward = forward;
            let start = std::time::Instant::now();
            // A progress bar on a terminal; indicatif draws nothing when stderr is not one.
            let bar = indicatif::ProgressBar::new(0);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames").expect("valid template"),
            );
            bar.set_message("fitting");
            let imp = sinew::mocap::import_bvh_with_progress(&clip, &base, &options, &mut |done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            })?;
            bar.finish_and_clear();
            let scaled = imp.model.compile()?;
            let name = bvh.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            if out.extension().is_some_and(|e| e == "json") {
                let fit = sinew::solver::motion::FitOptions { spacing, smoothing: 1e-4 };
                let (mut file, _) = sinew::motion_file::MotionFile::from_samples(&scaled, &imp.time, &imp.q, &fit)?;
                file.name.clone_from(&name);
                file.credits = sinew::motion_file::CMU_CREDIT.into();
                file.source = format!(
                    "{} via `sinew import` (IK RMS joint-centre error {:.4} m)",
                    bvh.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
                    imp.report.rms_joint_error
                );
                file.model = model.clone();
                file.scale = imp.scale.clone();
                file.write(&out)?;
            } else {
                sinew::io::write_storage(&sinew::motion_file::mot_storage(&scaled, &name, &imp.time, &imp.q), &out)?;
            }
            if let Some(p) = report {
                std::fs::write(&p, serde_json::to_string_pretty(&imp.report)? + "\n")
                    .with_context(|| format!("writing {}", p.display()))?;
            }
            eprintln!(
                "{} frames in {:.0} ms; RMS joint-centre error {:.4} m (max {:.4} m) -> {}",
                imp.report.frames,
                start.elapsed().as_secs_f64() * 1e3,
                imp.report.rms_joint_error,
                imp.report.max_joint_error,
                out.display()
            );
        }
        Command::Export { motion, out, bvh, rate } => {
            let file = match sinew::motion_file::embedded(&motion) {
                Some(f) => f,
                None => sinew::motion_file::MotionFile::read(std::path::Path::new(&motion))?,
            };
            let base = sinew::load_model(if file.model.is_empty() { "gait2392" } else { &file.model })?;
            let model = file.scaled_model(&base)?.compile()?;
            let m = file.motion_for(&model, std::path::Path::new(&motion))?;
            if out.extension().is_some_and(|e| e == "bvh") {
                let clip_path =
                    bvh.context("`.bvh` output needs --bvh ORIGINAL.bvh (the clip the motion came from)")?;
                let clip = sinew::io::bvh::read_bvh(&clip_path)?;
                let options = sinew::mocap::BvhImportOptions::cmu();
                let imp = sinew::mocap::import_bvh(&clip, &base, &options)?;
                // The edited motion at the clip's frame times.
                let edited = m.sample_at(&imp.time);
                let out_clip = sinew::mocap::transfer_edit(&clip, &options, &imp.model.compile()?, &imp.q, &edited)?;
                sinew::io::bvh::write_bvh(&out_clip, &out)?;
                eprintln!("{} frames on the rig of {} -> {}", edited.len(), clip_path.display(), out.display());
            } else if out.extension().is_some_and(|e| e == "glb") {
                let (time, q) = m.resample(rate.unwrap_or(file.sample_rate))?;
                let bytes = sinew::io::glb::glb_bytes(&model, &file.name, &time, &q);
                std::fs::write(&out, bytes).with_context(|| format!("writing {}", out.display()))?;
                eprintln!("{} frames -> {}", time.len(), out.display());
            } else {
                let (time, q) = m.resample(rate.unwrap_or(file.sample_rate))?;
                sinew::io::write_storage(&sinew::motion_file::mot_storage(&model, &file.name, &time, &q), &out)?;
                eprintln!("{} frames -> {}", time.len(), out.display());
            }
        }
        Command::Transform {
            motion,
            model,
            conditions,
            strength,
            gravity_tilt,
            band,
            scale_height,
            mass,
            repetitions,
            rest,
            fatigue_model,
            fatigability,
            window,
            rate,
            iterations,
            tracking_weight,
            balance,
            out,
            bvh,
            report,
        } => {
            let (file, spec, mut m) = load_motion(&motion, &model)?;
            if let Some((t0, t1)) = window {
                m = sinew::spacetime::crop(&m, t0, t1)?;
            }
            let mut cond = match &conditions {
                Some(p) => serde_json::from_str::<sinew::conditions::Conditions>(
                    &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
                )
                .with_context(|| format!("{}: not a conditions JSON", p.display()))?,
                None => sinew::conditions::Conditions::default(),
            };
            cond.strength.extend(strength);
            if let Some(d) = gravity_tilt {
                cond.gravity = sinew::conditions::Gravity::Tilt { degrees: d };
            }
            cond.bands.extend(band);
            if let Some(h) = scale_height {
                cond.height_factor = h;
            }
            if mass.is_some() {
                cond.mass = mass;
            }
            if let Some(n) = repetitions {
                cond.repetitions = Some(sinew::conditions::Repetitions {
                    count: n,
                    rest,
                    model: if fatigue_model.eq_ignore_ascii_case("ph") {
                        sinew::model::fatigue::FatigueModel::Ph
                    } else {
                        sinew::model::fatigue::FatigueModel::ThreeCompartment
                    },
                    fatigability,
                });
            }
            let mut options = sinew::transform::TransformOptions {
                sample_rate: rate,
                first_pass_iterations: iterations,
                iterations,
                ..Default::default()
            };
            if let Some(w) = tracking_weight {
                options.weights.tracking = w;
            }
            if balance == "zmp" {
                options.balance = sinew::spacetime::BalanceTerm::Zmp;
            }
            let bar = progress_bar(1 + cond.repetitions.as_ref().map_or(1, |r| r.count));
            let mut obs = |p: &sinew::transform::Progress| {
                bar.set_position(p.pass as u64);
                bar.set_message(format!(
                    "{} it {} J {:.3e} total {:.3e}",
                    p.name, p.iterate.iteration, p.iterate.terms.j, p.iterate.terms.total
                ));
                sinew::spacetime::Control::Continue
            };
            let result = sinew::transform::transform(&spec, &m, &cond, &options, &mut obs)?;
            bar.finish_and_clear();
            let r = &result.report;
            for p in &r.passes {
                eprintln!(
                    "{:>14}: J {:.4e} -> {:.4e}, total {:.4e} -> {:.4e}, {} iterations, {:.2} s ({:?})",
                    p.name, p.before.j, p.after.j, p.before.total, p.after.total, p.iterations, p.seconds, p.status
                );
            }
            let name = format!("{} (transformed)", file.name);
            let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
            match ext {
                "glb" => {
                    let (time, q) = result.motion.resample(file.sample_rate.min(120.0))?;
                    std::fs::write(&out, sinew::io::glb::glb_bytes(&result.model, &name, &time, &q))
                        .with_context(|| format!("writing {}", out.display()))?;
                }
                "json" => {
                    let (time, q) = result.motion.resample(file.sample_rate.min(120.0))?;
                    let mut scale = file.scale.clone();
                    for f in &mut scale.default_factors {
                        *f *= cond.height_factor;
                    }
                    for (_, f) in &mut scale.body_factors {
                        for x in f.iter_mut() {
                            *x *= cond.height_factor;
                        }
                    }
                    if cond.mass.is_some() {
                        scale.final_mass = cond.mass;
                    }
                    let fit = sinew::solver::motion::FitOptions { spacing: file.spacing, smoothing: file.smoothing };
                    let (mut mf, _) = sinew::motion_file::MotionFile::from_samples(&result.model, &time, &q, &fit)?;
                    mf.name = name.clone();
                    mf.credits = file.credits.clone();
                    mf.source = format!("sinew transform of {}", file.source);
                    mf.model = file.model.clone();
                    // The file's scale set times the height factor (per body axis).
                    mf.scale = scale;
                    mf.write(&out)?;
                }
                "bvh" => {
                    let clip_path =
                        bvh.context("`.bvh` output needs --bvh ORIGINAL.bvh (the clip the motion came from)")?;
                    anyhow::ensure!(
                        window.is_none() && cond.height_factor == 1.0,
                        "`.bvh` output needs the whole motion on the clip's body (no --window, no --scale-height)"
                    );
                    let clip = sinew::io::bvh::read_bvh(&clip_path)?;
                    let options = sinew::mocap::BvhImportOptions::cmu();
                    let base = sinew::load_model(&model)?;
                    let imp = sinew::mocap::import_bvh(&clip, &base, &options)?;
                    // The clip's frame times, stretched to the result's duration.
                    let times: Vec<f64> = imp.time.iter().map(|t| t * result.motion.duration / m.duration).collect();
                    let edited = result.motion.sample_at(&times);
                    let out_clip =
                        sinew::mocap::transfer_edit(&clip, &options, &imp.model.compile()?, &imp.q, &edited)?;
                    sinew::io::bvh::write_bvh(&out_clip, &out)?;
                }
                _ => {
                    let (time, q) = result.motion.resample(file.sample_rate.min(120.0))?;
                    sinew::io::write_storage(&sinew::motion_file::mot_storage(&result.model, &name, &time, &q), &out)?;
                }
            }
            eprintln!("-> {}", out.display());
            if let Some(p) = report {
                std::fs::write(&p, serde_json::to_string_pretty(r)? + "\n")
                    .with_context(|| format!("writing {}", p.display()))?;
                eprintln!("report -> {}", p.display());
            }
        }
        Command::Demo { experiment, out, repetitions, fatigability, rate, iterations } => {
            let exp = sinew::experiments::Experiment::from_name(&experiment).context("unknown experiment")?;
            let options = sinew::experiments::ExperimentOptions {
                transform: sinew::transform::TransformOptions {
                    sample_rate: rate,
                    first_pass_iterations: iterations,
                    iterations,
                    ..Default::default()
                },
                repetitions,
                fatigability,
                ..Default::default()
            };
            let bar = progress_bar(1);
            let mut obs = |label: &str, p: &sinew::transform::Progress| {
                bar.set_length(p.passes as u64);
                bar.set_position(p.pass as u64);
                bar.set_message(format!("{label}: {} it {} J {:.3e}", p.name, p.iterate.iteration, p.iterate.terms.j));
                sinew::spacetime::Control::Continue
            };
            let start = std::time::Instant::now();
            let outcome = sinew::experiments::run_experiment(exp, &options, &mut obs)?;
            bar.finish_and_clear();
            for f in &outcome.figures {
                println!("{:<70} {:.6}", f.name, f.value);
            }
            for c in &outcome.checks {
                println!("[{}] {}", if c.holds { "holds" } else { "FAILS" }, c.claim);
            }
            let files = sinew::experiments::write_outcome(&outcome, &out)?;
            eprintln!("{} files in {} ({:.1} s)", files.len(), out.display(), start.elapsed().as_secs_f64());
        }
        Command::Balance { motion, contact_height, contact_speed, out } => {
            let model = load(&motion.model)?;
            let g = motion.gravity.map_or(model.gravity, nalgebra::Vector3::from);
            let storage = sinew::io::read_storage(&motion.motion)?;
            let st = sinew::pipeline::motion_states(
                &model,
                &storage,
                &motion.motion,
                motion.lowpass_hz,
                motion.start,
                motion.end,
            )?;
            let thresholds =
                sinew::dynamics::ContactThresholds { max_height: contact_height, max_speed: contact_speed };
            anyhow::ensure!(!model.contact_points().is_empty(), "model `{}` has no contact points", model.name());
            let frames = sinew::pipeline::balance_over_motion(&model, &st, &g, &thresholds);
            std::fs::write(&out, sinew::report::balance_csv(&model, &frames))
                .with_context(|| format!("writing {}", out.display()))?;
            let supported = frames.iter().filter(|f| f.balance.supported).count();
            eprintln!("{} frames, {supported} supported by the feet -> {}", frames.len(), out.display());
        }
    }
    Ok(())
}
