//! Transform a motion: the nearest motion the changed body (or world) can perform
//! (first pass: the capture made feasible for the default body; second pass: the conditions).

use anyhow::Result;

use crate::args::*;

/// Arguments of `sinew transform`.
#[derive(clap::Args)]
pub struct TransformArgs {
    /// The motion: `walk`, `kick_front`, `kick_side` (embedded; `walk_fullbody` and `kick_front_fullbody` on `fullbody`), a Sinew motion `.json`, an
    /// OpenSim `.mot`/`.sto` (coordinates of MODEL, low-passed at 6 Hz) or a CMU `.bvh` clip
    /// (imported onto MODEL first).
    #[arg(long)]
    pub motion: String,
    /// The base model (`gait2392`, `fullbody`, a .osim or Sinew .json). A Sinew motion's scale set is
    /// applied to it; a `.mot` must be of this model.
    #[arg(long, default_value = "gait2392")]
    pub model: String,
    /// Conditions from a JSON file: a conditions object, or a `--report` of an earlier run (its
    /// `conditions`); flags below add to it.
    #[arg(long)]
    pub conditions: Option<PathBuf>,
    /// Strength multiplier on the active part of a group or muscle, `GROUP=FACTOR` (repeatable).
    #[arg(long = "strength", value_parser = parse_strength)]
    pub strength: Vec<(String, f64)>,
    /// Gravity tilted by DEG about the lateral axis (positive: uphill), within ±90.
    #[arg(long = "gravity-tilt", value_parser = parse_finite, allow_hyphen_values = true)]
    pub gravity_tilt: Option<f64>,
    /// Elastic band `body=calcn_r,anchor=X:Y:Z,k=N_PER_M[,at=X:Y:Z][,rest=M]` (repeatable; anchor in ground, `at` in the body).
    #[arg(long = "band", value_parser = parse_band)]
    pub band: Vec<sinew::dynamics::ElasticBand>,
    /// Body height factor (uniform scaling), within [0.3, 3].
    #[arg(long = "scale-height", value_parser = parse_scale_height, allow_hyphen_values = true)]
    pub scale_height: Option<f64>,
    /// Body mass [kg], within (10, 500].
    #[arg(long, value_parser = parse_mass, allow_hyphen_values = true)]
    pub mass: Option<f64>,
    /// Repetitions (fatigue between them), at most 1000.
    #[arg(long, value_parser = parse_repetitions, allow_hyphen_values = true)]
    pub repetitions: Option<usize>,
    /// Rest between repetitions [s].
    #[arg(long, default_value_t = 1.0, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub rest: f64,
    /// Fatigue model: `3cc` (three-compartment) or `ph` (the paper's, reconstructed).
    #[arg(long = "fatigue-model", default_value = "3cc", value_parser = ["3cc", "ph", "pH"])]
    pub fatigue_model: String,
    /// Fatigability factor (1 = calibrated endurance parameters).
    #[arg(long, default_value_t = 1.0, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub fatigability: f64,
    /// Only the part `T0,T1` of the motion [s]: the output is exactly this window. It is
    /// optimized with --window-padding of the motion around it, so that its ends move as the
    /// motion around them does (not as free ends).
    #[arg(long, value_parser = parse_window)]
    pub window: Option<(f64, f64)>,
    /// Motion optimized on each side of --window and left out of the output [s] (less where the
    /// motion ends; 0: the window alone, its ends free).
    #[arg(long = "window-padding", default_value_t = sinew::transform::WINDOW_PADDING, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub window_padding: f64,
    /// Objective sample rate [Hz], within (0, 1000].
    #[arg(long, default_value_t = 60.0, value_parser = parse_rate, allow_hyphen_values = true)]
    pub rate: f64,
    /// Iteration limit per pass (accepted Gauss–Newton steps), at most 100000.
    #[arg(long, default_value_t = 400, value_parser = parse_iterations, allow_hyphen_values = true)]
    pub iterations: usize,
    /// Weight of the first pass's tracking term [N²·m² per rad²] (lower: the capture may
    /// change more to become feasible; the changed body's passes use --style-weight).
    #[arg(long = "tracking-weight", value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub tracking_weight: Option<f64>,
    /// How much the changed body spares its muscles: the effort weight ε on Σ (f/(s F0))² of
    /// the passes after the first, within [0, 100] (default 1; a weakened muscle's force costs
    /// 1/s² as much).
    #[arg(long = "effort-weight", value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub effort_weight: Option<f64>,
    /// How closely the changed body keeps the capture's style: the tracking weight of the
    /// passes after the first [N²·m² per rad²] (default 2000).
    #[arg(long = "style-weight", value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub style_weight: Option<f64>,
    /// How freely the changed body takes another posture: the weight of each coordinate's mean
    /// deviation from the capture in the passes after the first [N²·m² per rad²] (the changes
    /// about the mean keep the style weight). Default: a thousandth of the style weight under
    /// tilted gravity (a body leans into a slope throughout), else the style weight.
    #[arg(long = "posture-weight", value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub posture_weight: Option<f64>,
    /// Weight of the boundary term [N²·m²·s per (rad/s)²]: the speeds at the window's two ends
    /// held near the capture's (0: free ends; default 100).
    #[arg(long = "boundary-weight", value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub boundary_weight: Option<f64>,
    /// Stance edges [s]: within this time of a planned heel strike, toe-off, landing or
    /// take-off a contact point may push as much as it is low, so stance timing can move
    /// (default 0: the plan alone; a pushing point must stand still there too; 0.1 lowers the
    /// residual a little, at more iterations).
    #[arg(long = "contact-edge", value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub contact_edge: Option<f64>,
    /// Re-plan the stance edges up to N times from the residual: frames beside a stance where
    /// the residual stays above 2 N·m and the foot is within 10 cm of the floor become stance,
    /// and the first pass resumes (each round only if J falls; 0: off, the default; 5 lowers
    /// the CMU jump's residual from 6.1 to 2.5 N·m, at about four times the time)
    #[arg(long = "stance-replans", default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=20))]
    pub stance_replans: u8,
    /// Refine the first pass up to N times: where its residual stays above 2 N·m, or its
    /// result is feasible at its frames but not halfway between them (fast motions: runs,
    /// jumps, kicks), it runs again on frames and spline knots twice as dense, from its result
    /// (0: keep --rate and 0.05 s knots; default 1; knots no denser than 0.025 s)
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(0..=3))]
    pub refinements: u8,
    /// Relax the first pass's tracking up to N times: while it ends (converged or stalled) with
    /// a residual above 2 N·m at its frames or between them, its tracking weight is halved and
    /// it goes on from its result, kept if more feasible (the base transform asks for the
    /// nearest feasible motion; a kick's snap or a run's touchdowns may need to leave the
    /// capture more; 0: off; default 3, down to an eighth of the weight)
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(0..=6))]
    pub relaxations: u8,
    /// Balance term of J: `root` (the wrench the chosen ground reaction cannot supply) or
    /// `zmp` (the paper's τ₊ of the ZMP against the support polygon, no chosen ground reaction).
    #[arg(long, default_value = "root", value_parser = ["root", "zmp"])]
    pub balance: String,
    /// Which contact points may push (the contact plan of each pass).
    #[command(flatten)]
    pub contact: ContactArgs,
    /// Output `.mot`, `.glb`, `.json` (Sinew motion) or `.bvh` (needs --bvh).
    #[arg(long)]
    pub out: PathBuf,
    /// For `.bvh` output: the clip the motion was imported from.
    #[arg(long)]
    pub bvh: Option<PathBuf>,
    #[command(flatten)]
    pub clip: BvhArgs,
    /// JSON report: conditions, J and every term before and after each pass, iterations, time, signatures.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// When a pass fails, still write its best iterate (and the report); the exit status is
    /// non-zero all the same.
    #[arg(long = "keep-best")]
    pub keep_best: bool,
    /// A result that is not feasible (residual RMS above 2 N·m) or a pass that has not
    /// converged is a failure: exit non-zero and write nothing (unless --keep-best).
    #[arg(long = "require-feasible")]
    pub require_feasible: bool,
}

/// Runs `sinew transform`.
pub fn run(args: TransformArgs) -> Result<()> {
    // The outputs are checked before anything is read or computed.
    let mut inputs: Vec<&Path> = vec![Path::new(&args.motion), Path::new(&args.model)];
    inputs.extend(args.conditions.as_deref());
    inputs.extend(args.bvh.as_deref());
    inputs.extend(args.clip.joints.as_deref());
    let mut outputs: Vec<(&str, &Path, &[&str])> = vec![("--out", &args.out, MOTION)];
    if let Some(p) = &args.report {
        outputs.push(("--report", p, JSON));
    }
    if let Some(p) = &args.clip.write_joint_map {
        outputs.push(("--write-joint-map", p, JOINT_MAP));
    }
    check_outputs(&inputs, &outputs)?;
    let job = sinew::job::TransformJob {
        motion: args.motion.clone(),
        model: args.model.clone(),
        conditions: conditions(&args)?,
        window: args.window.map(|(a, b)| [a, b]),
        window_padding: args.window_padding,
        settings: settings(&args)?,
    };
    // A `.bvh` output carries the edit back onto the clip's own skeleton: said before computing.
    if sinew::output::Format::of(&args.out)? == sinew::output::Format::Bvh {
        anyhow::ensure!(
            job.window.is_none() && job.conditions.height_factor == 1.0,
            "--out {}: `.bvh` output needs the whole motion on the clip's body (no --window, no --scale-height)",
            args.out.display()
        );
        anyhow::ensure!(
            args.bvh.is_some() || args.motion.to_ascii_lowercase().ends_with(".bvh"),
            "--out {}: `.bvh` output needs --bvh ORIGINAL.bvh (the clip the motion came from)",
            args.out.display()
        );
    }
    let source = sinew::job::read_source(&job)?;
    let bvh = match &source {
        sinew::input::Source::Bvh(clip, _) => Some(args.clip.options(clip)?),
        _ => None,
    };
    let prepared = sinew::job::prepare_source(&job, &source, bvh)?;
    if let Some(imp) = &prepared.opened.bvh {
        report_import(imp, std::path::Path::new(&args.motion), args.clip.strict)?;
    }
    // What the contact plan found on the input: the belt, and a warning where the data give no
    // stance where the dynamics need one (times in the clip's).
    for m in prepared.contact_messages() {
        match m.strip_prefix("warning: ") {
            Some(w) => eprintln!("warning: {}: {w}", args.motion),
            None => eprintln!("{}: {m}", args.motion),
        }
    }
    let (cond, options) = (&job.conditions, &prepared.options);
    // The posture weight the rule chose, said (a tilted body may lean at a thousandth of the
    // style's price).
    if cond.posture_weight.is_none()
        && let Some(w) = cond.posture_for(nalgebra::Vector3::from(prepared.opened.spec.gravity))
    {
        eprintln!(
            "{}: gravity turned: the changed body's mean posture costs {w} (a thousandth of the style weight; --posture-weight to change)",
            args.motion
        );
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
    let result = sinew::job::execute(&prepared, &mut obs)?;
    bar.finish_and_clear();
    let r = &result.report;
    for p in &r.passes {
        eprintln!(
            "{:>14}: J {:.4e} -> {:.4e}, total {:.4e} -> {:.4e}, {} iterations, {:.2} s ({:?})",
            p.name, p.before.j, p.after.j, p.before.total, p.after.total, p.iterations, p.seconds, p.status
        );
    }
    if let Some(last) = r.last() {
        // Feasibility is said plainly, converged or not.
        if last.feasible() {
            eprintln!("{:>14}: {}", "result", last.describe());
        } else {
            eprintln!("warning: {}: {}", last.name, last.describe());
            let (near, all) = last.residual.spans_at_stance_edges(&result.frames, 0.05);
            if options.contact_edge == 0.0 && options.stance_replans == 0 && all > 0 && 2 * near >= all {
                eprintln!(
                    "hint: {near} of the {all} stretches of large residual lie within 0.05 s of a planned heel strike, \
                     toe-off, landing or take-off, where the contact plan is fixed: --stance-replans 5 extends the \
                     stances there from the residual, or --contact-edge 0.05 (or 0.1) lets the stance timing move; \
                     either may lower the residual (at more iterations)"
                );
            }
        }
    }
    let mut failures = pass_failures(&r.passes);
    if args.require_feasible {
        for p in &r.passes {
            if matches!(p.status, sinew::spacetime::Status::MaxIterations | sinew::spacetime::Status::Stalled) {
                failures.push(format!("{}: not converged (--require-feasible)", p.name));
            }
        }
        if let Some(last) = r.last().filter(|p| !p.feasible()) {
            failures.push(format!(
                "{}: residual RMS {:.3} N·m at its frames, {} between them, not feasible (--require-feasible)",
                last.name,
                last.residual.rms,
                last.between_frames_rms().map_or("not checked".to_string(), |b| format!("{b:.3}"))
            ));
        }
    }
    if !failures.is_empty() && !args.keep_best {
        anyhow::bail!(
            "the transformation failed, nothing written ({}); --keep-best writes the best iterate anyway",
            failures.join("; ")
        );
    }
    let outcome = sinew::job::Outcome { prepared, transformed: result };
    write_result(&args, &outcome)?;
    let r = &outcome.transformed.report;
    eprintln!("-> {}", args.out.display());
    if let Some(p) = &args.report {
        write_atomic(p, (serde_json::to_string_pretty(r)? + "\n").as_bytes())?;
        eprintln!("report -> {}", p.display());
    }
    if !failures.is_empty() {
        anyhow::bail!(
            "the transformation failed ({}); {} holds the best iterate of a failed run (--keep-best)",
            failures.join("; "),
            args.out.display()
        );
    }
    Ok(())
}

/// The passes that failed (status `Failed` or `Cancelled`, or non-finite terms), one message
/// each; a warning for each pass that stopped at its iteration limit.
pub fn pass_failures(passes: &[sinew::transform::PassReport]) -> Vec<String> {
    use sinew::spacetime::Status;
    let mut failures = Vec::new();
    for p in passes {
        let finite = p.after.j.is_finite() && p.after.total.is_finite();
        match p.status {
            Status::Failed | Status::Cancelled => {
                failures.push(format!("{}: {:?}: {}", p.name, p.status, p.reason));
            }
            _ if !finite => {
                failures.push(format!("{}: non-finite terms (J {}, total {})", p.name, p.after.j, p.after.total));
            }
            Status::Stalled => eprintln!(
                "warning: {}: not converged after {} iterations, J {:.4e}: {} (the result is the best iterate)",
                p.name, p.iterations, p.after.j, p.reason
            ),
            Status::MaxIterations => eprintln!(
                "warning: {}: not converged after {} iterations, J {:.4e} ({}): the result is the best iterate so far (raise --iterations)",
                p.name, p.iterations, p.after.j, p.reason
            ),
            Status::Converged => {}
        }
    }
    failures
}

/// The conditions: a conditions file, then the flags added to it.
fn conditions(args: &TransformArgs) -> Result<sinew::transform::Conditions> {
    let mut cond = match &args.conditions {
        Some(p) => {
            let text = sinew::io::read_text(p, sinew::io::MAX_INPUT_BYTES)?;
            // A report of an earlier run carries its conditions: take them (strictly parsed).
            let report = serde_json::from_str::<serde_json::Value>(&text)
                .ok()
                .filter(|v| v.get("passes").is_some())
                .and_then(|v| v.get("conditions").map(ToString::to_string));
            sinew::transform::Conditions::from_json(report.as_deref().unwrap_or(&text), p)?
        }
        None => sinew::transform::Conditions::default(),
    };
    cond.strength.extend(args.strength.iter().cloned());
    if let Some(d) = args.gravity_tilt {
        cond.gravity = sinew::transform::Gravity::Tilt { degrees: d };
    }
    cond.bands.extend(args.band.iter().cloned());
    if let Some(h) = args.scale_height {
        cond.height_factor = h;
    }
    if args.mass.is_some() {
        cond.mass = args.mass;
    }
    if args.effort_weight.is_some() {
        cond.effort_weight = args.effort_weight;
    }
    if args.posture_weight.is_some() {
        cond.posture_weight = args.posture_weight;
    }
    if args.style_weight.is_some() {
        cond.style_weight = args.style_weight;
    }
    if let Some(n) = args.repetitions {
        cond.repetitions = Some(sinew::transform::Repetitions {
            count: n,
            rest: args.rest,
            model: if args.fatigue_model.eq_ignore_ascii_case("ph") {
                sinew::model::fatigue::FatigueModel::Ph
            } else {
                sinew::model::fatigue::FatigueModel::ThreeCompartment
            },
            fatigability: args.fatigability,
        });
    }
    Ok(cond)
}

/// The optimizer's and the contact plan's settings from the flags.
fn settings(args: &TransformArgs) -> Result<sinew::job::JobSettings> {
    Ok(sinew::job::JobSettings {
        rate: args.rate,
        iterations: args.iterations,
        tracking_weight: args.tracking_weight,
        boundary_weight: args.boundary_weight,
        contact_edge: args.contact_edge,
        stance_replans: usize::from(args.stance_replans),
        refinements: usize::from(args.refinements),
        relaxations: usize::from(args.relaxations),
        balance: if args.balance == "zmp" {
            sinew::spacetime::BalanceTerm::Zmp
        } else {
            sinew::spacetime::BalanceTerm::RootResidual
        },
        contact: args.contact.settings(None)?,
    })
}

/// Writes the transformed motion in the format of `--out` (`.bvh`: onto the clip of `--bvh`,
/// or of the input itself, imported again with the same flags).
fn write_result(args: &TransformArgs, outcome: &sinew::job::Outcome) -> Result<()> {
    let (base, opened) = (&outcome.prepared.base, &outcome.prepared.opened);
    if sinew::output::Format::of(&args.out)? != sinew::output::Format::Bvh {
        return Ok(outcome.save(&args.out, None)?);
    }
    let clip_path = match &args.bvh {
        Some(p) => p.clone(),
        None if args.motion.to_ascii_lowercase().ends_with(".bvh") => PathBuf::from(&args.motion),
        None => anyhow::bail!("`.bvh` output needs --bvh ORIGINAL.bvh (the clip the motion came from)"),
    };
    let clip = sinew::io::bvh::read_bvh(&clip_path)?;
    let import = match &opened.bvh {
        Some(imp) if args.bvh.is_none() => imp.clone(),
        _ => crate::export::import_like(&clip, base, &opened.file, &args.clip)?,
    };
    outcome.save(&args.out, Some(sinew::output::Rig { clip: &clip, import: &import }))?;
    Ok(())
}
