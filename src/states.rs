//! Motion-level pipelines: coordinates from a motion file into model states (filtered,
//! differentiated), inverse dynamics over a motion with or without measured loads, contact
//! phases and the balance term per frame.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use sinew_dynamics::contact::{ContactPointState, contact_states};
use sinew_dynamics::{
    Balance, ContactThresholds, Data, Environment, PointLoad, SupportPolygon, balance, momentum, rnea,
};
use sinew_io::{ExternalLoads, ImportError, Storage};
use sinew_model::spec::MotionType;
use sinew_model::{BodyId, Model};
use sinew_solver::motion::Motion;

use crate::input::signal::{SignalError, filter_coordinates};

/// Why a motion pipeline failed. Each variant names the file or argument to check.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StatesError {
    /// A file could not be read or parsed.
    #[error(transparent)]
    Import(#[from] ImportError),
    /// Filtering or differentiation failed.
    #[error("{path}: {source}")]
    Signal {
        /// The motion file.
        path: PathBuf,
        /// The cause.
        source: SignalError,
    },
    /// The motion lacks columns for some of the model's coordinates.
    #[error(
        "the motion has no column for the model coordinate(s) {missing:?}; check that it was made for this model ({path})"
    )]
    MissingCoordinates {
        /// The motion file.
        path: PathBuf,
        /// Coordinates without a column.
        missing: Vec<String>,
    },
    /// An external load acts on a body the model does not have.
    #[error("external force `{load}` is applied to body `{body}`, which the model does not have ({path})")]
    UnknownLoadBody {
        /// The loads file.
        path: PathBuf,
        /// The `<ExternalForce>` name.
        load: String,
        /// The body name.
        body: String,
    },
    /// A bad argument (time window, gravity, ...).
    #[error("{what}: {message}")]
    InvalidArgument {
        /// Which argument.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Model states along a motion: per frame `q`, `v`, `a` in the model's coordinate order (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct MotionStates {
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// Coordinates per frame \[rad, m\].
    pub q: Vec<Vec<f64>>,
    /// Speeds per frame \[rad/s, m/s\].
    pub v: Vec<Vec<f64>>,
    /// Accelerations per frame \[rad/s², m/s²\].
    pub a: Vec<Vec<f64>>,
}

impl MotionStates {
    /// The smallest time between two consecutive frames \[s\] (0 for fewer than two): a
    /// filtered motion's uniform grid step.
    #[must_use]
    pub fn step(&self) -> f64 {
        let step = self.time.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        if step.is_finite() { step } else { 0.0 }
    }

    /// Every `step`-th frame, starting with the first (`step` 0 or 1 keeps all).
    #[must_use]
    pub fn every(self, step: usize) -> Self {
        if step <= 1 {
            return self;
        }
        let pick = |v: Vec<Vec<f64>>| v.into_iter().step_by(step).collect();
        Self { time: self.time.into_iter().step_by(step).collect(), q: pick(self.q), v: pick(self.v), a: pick(self.a) }
    }
}

/// Coordinates of `motion` (a `.mot`/`.sto` with one column per coordinate, degrees or
/// radians as its header says) mapped onto `model`, low-pass filtered at `lowpass_hz` (zero
/// phase, OpenSim's ID-tool processing; `None` = no filter) and differentiated by splines,
/// at the motion's frames in `[t0, t1]` (`None` = the whole motion).
///
/// # Errors
/// [`StatesError::MissingCoordinates`] naming the coordinates without a column;
/// [`StatesError::Signal`] for a too-short motion, a bad cutoff or window.
pub fn motion_states(
    model: &Model,
    motion: &Storage,
    path: &Path,
    lowpass_hz: Option<f64>,
    t0: Option<f64>,
    t1: Option<f64>,
) -> Result<MotionStates, StatesError> {
    // A coupled coordinate follows its independent one whether or not the file has its column.
    let missing: Vec<String> = model
        .coordinates()
        .iter()
        .enumerate()
        .filter(|(k, c)| motion.column(&c.name).is_none() && model.coupler_of(*k).is_none())
        .map(|(_, c)| c.name.clone())
        .collect();
    if !missing.is_empty() {
        return Err(StatesError::MissingCoordinates { path: path.to_owned(), missing });
    }
    let rotational = |label: &str| {
        model.coordinate_id(label).is_some_and(|c| model.coordinates()[c.index()].motion_type == MotionType::Rotational)
    };
    let time = motion.time();
    let (start, end) = (t0.unwrap_or(time[0]), t1.unwrap_or(time[time.len() - 1]));
    let filtered = filter_coordinates(motion, &rotational, lowpass_hz, start, end)
        .map_err(|source| StatesError::Signal { path: path.to_owned(), source })?;
    let nf = filtered.time.len();
    let columns: Vec<usize> = model
        .coordinates()
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let name = model.coupler_of(k).map_or(&c.name, |cp| &model.coordinates()[cp.independent.index()].name);
            filtered.index(name).expect("checked above")
        })
        .collect();
    let frame = |data: &Vec<Vec<f64>>, f: usize, values: bool| {
        let mut out = columns.iter().map(|&k| data[k][f]).collect::<Vec<f64>>();
        if values {
            model.enforce_couplers(&mut out);
        } else {
            model.enforce_coupler_rates(&mut out);
        }
        out
    };
    Ok(MotionStates {
        time: filtered.time.clone(),
        q: (0..nf).map(|f| frame(&filtered.q, f, true)).collect(),
        v: (0..nf).map(|f| frame(&filtered.qdot, f, false)).collect(),
        a: (0..nf).map(|f| frame(&filtered.qddot, f, false)).collect(),
    })
}

/// States of a spline motion at `rate` Hz from `t0` to `t1` \[s\] (clamped to the motion),
/// evaluated analytically (no filtering: a spline is already smooth).
#[must_use]
pub fn states_of_motion(motion: &Motion, t0: f64, t1: f64, rate: f64) -> MotionStates {
    let (t0, t1) = (t0.clamp(0.0, motion.duration), t1.clamp(0.0, motion.duration));
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((t1 - t0) * rate).round().max(1.0) as usize;
    #[allow(clippy::cast_precision_loss)]
    let times: Vec<f64> = (0..=n).map(|k| t0 + (t1 - t0) * k as f64 / n as f64).collect();
    states_at(motion, &times)
}

/// States of a spline motion at the times `times` \[s\] (each clamped to the motion).
#[must_use]
pub fn states_at(motion: &Motion, times: &[f64]) -> MotionStates {
    let nq = motion.n_coordinates();
    let mut st = MotionStates {
        time: Vec::with_capacity(times.len()),
        q: Vec::with_capacity(times.len()),
        v: Vec::with_capacity(times.len()),
        a: Vec::with_capacity(times.len()),
    };
    for &t in times {
        let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        motion.eval(t.clamp(0.0, motion.duration), &mut q, &mut v, &mut a);
        st.time.push(t);
        st.q.push(q);
        st.v.push(v);
        st.a.push(a);
    }
    st
}

/// Resolves the bodies of an ExternalLoads file against the model.
///
/// # Errors
/// [`StatesError::UnknownLoadBody`] for a load on a body the model lacks.
pub fn load_bodies(model: &Model, loads: &ExternalLoads) -> Result<Vec<BodyId>, StatesError> {
    loads
        .forces()
        .iter()
        .map(|f| {
            model.body_id(&f.applied_to_body).ok_or_else(|| StatesError::UnknownLoadBody {
                path: loads.path().to_owned(),
                load: f.name.clone(),
                body: f.applied_to_body.clone(),
            })
        })
        .collect()
}

/// The measured loads at time `t` as point loads on `bodies` (from [`load_bodies`]), written
/// into `out` (`applied` is scratch); clears `out` when there are no loads. A time less than
/// `step` \[s\] beyond either end of the load data takes that end's loads: a filtered motion's
/// states sit on its resampled grid, whose stamps may reach up to one step past the data's first
/// or last time, as in OpenSim (the Hamner run's filtered IK starts 2 µs before its force data).
///
/// # Errors
/// A time farther outside the loads' data.
pub fn loads_at(
    loads: Option<&ExternalLoads>,
    bodies: &[BodyId],
    t: f64,
    step: f64,
    applied: &mut Vec<sinew_io::AppliedLoad>,
    out: &mut Vec<PointLoad>,
) -> Result<(), StatesError> {
    out.clear();
    if let Some(l) = loads {
        let (first, last) = l.time_range();
        let t = if (first - step..first).contains(&t) {
            first
        } else if t > last && t - last < step {
            last
        } else {
            t
        };
        l.loads_at_into(t, applied)?;
        for (load, body) in applied.iter().zip(bodies) {
            out.push(PointLoad {
                body: *body,
                point: Vector3::from(load.point),
                force: Vector3::from(load.force),
                torque: Vector3::from(load.torque),
            });
        }
    }
    Ok(())
}

/// Model states from a long-format table `<frame column>,<time column>,coordinate,q,qdot,qddot`
/// (SI; e.g. `golden_so_kinematics.csv` with `frame` and `time`); coordinates left out keep
/// their defaults and zero speed and acceleration.
///
/// # Errors
/// Missing columns, unknown coordinates or bad numbers, naming the line.
pub fn states_from_long_table(
    model: &Model,
    t: &sinew_io::table::Table,
    frame: &str,
    time: &str,
) -> Result<MotionStates, ImportError> {
    let [fc, tc, cc, qc, vc, ac] = [frame, time, "coordinate", "q", "qdot", "qddot"].map(|c| t.require_column(c));
    let (fc, tc, cc, qc, vc, ac) = (fc?, tc?, cc?, qc?, vc?, ac?);
    let mut st = MotionStates { time: Vec::new(), q: Vec::new(), v: Vec::new(), a: Vec::new() };
    let mut current: Option<&str> = None;
    for (r, row) in t.rows.iter().enumerate() {
        if current != Some(row[fc].as_str()) {
            current = Some(row[fc].as_str());
            st.time.push(t.number(r, tc)?);
            st.q.push(model.default_q().iter().copied().collect());
            st.v.push(vec![0.0; model.nv()]);
            st.a.push(vec![0.0; model.nv()]);
        }
        let c = model
            .coordinate_id(&row[cc])
            .ok_or_else(|| ImportError::Table {
                path: t.path.clone(),
                line: t.lines[r],
                message: format!("unknown coordinate `{}`", row[cc]),
            })?
            .index();
        let f = st.time.len() - 1;
        st.q[f][c] = t.number(r, qc)?;
        st.v[f][c] = t.number(r, vc)?;
        st.a[f][c] = t.number(r, ac)?;
    }
    Ok(st)
}

/// Generalized forces per frame \[N·m, N\], `nv` each, in the model's coordinate order.
///
/// With `loads`, the measured loads (interpolated at each frame) enter as external forces, as
/// OpenSim's ID tool applies them; without, the root coordinates carry the wrench the
/// environment must supply.
///
/// # Errors
/// Loads on unknown bodies, or frames outside the loads' time range (a typed error naming
/// the data file and the time).
pub fn inverse_dynamics(
    model: &Model,
    states: &MotionStates,
    loads: Option<&ExternalLoads>,
    gravity: &Vector3<f64>,
) -> Result<Vec<Vec<f64>>, StatesError> {
    let bodies = match loads {
        Some(l) => load_bodies(model, l)?,
        None => Vec::new(),
    };
    let mut data = Data::new(model);
    let mut applied = Vec::new();
    let mut point_loads: Vec<PointLoad> = Vec::with_capacity(bodies.len());
    let mut out = Vec::with_capacity(states.time.len());
    let step = states.step();
    for (f, &t) in states.time.iter().enumerate() {
        loads_at(loads, &bodies, t, step, &mut applied, &mut point_loads)?;
        let env = Environment { gravity: *gravity, loads: &point_loads, bands: &[] };
        out.push(rnea(model, &mut data, &states.q[f], &states.v[f], &states.a[f], &env).iter().copied().collect());
    }
    Ok(out)
}

/// The generalized forces as an OpenSim-style storage: `<coordinate>_moment` for rotational,
/// `<coordinate>_force` for translational coordinates (`InverseDynamicsOutput.sto`'s layout).
#[must_use]
pub fn generalized_forces_storage(model: &Model, time: &[f64], tau: &[Vec<f64>]) -> Storage {
    let labels = model
        .coordinates()
        .iter()
        .map(|c| match c.motion_type {
            MotionType::Rotational => format!("{}_moment", c.name),
            MotionType::Translational => format!("{}_force", c.name),
        })
        .collect();
    let columns = (0..model.nv()).map(|c| tau.iter().map(|t| t[c]).collect()).collect();
    Storage::new("Inverse Dynamics Generalized Forces", labels, time.to_vec(), columns, false)
}

/// Balance of one frame with the contact points it was computed from.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameBalance {
    /// Time \[s\].
    pub time: f64,
    /// Centre of mass in ground \[m\].
    pub com: Vector3<f64>,
    /// Contact point states (model order).
    pub contacts: Vec<ContactPointState>,
    /// ZMP, support and `τ₊`.
    pub balance: Balance,
    /// Vertical force the environment must supply \[N\].
    pub normal_force: f64,
}

/// Per frame: the root wrench with no external loads, which contact points touch (height and
/// speed thresholds), the support polygon, ZMP and `τ₊`.
#[must_use]
pub fn balance_over_motion(
    model: &Model,
    states: &MotionStates,
    gravity: &Vector3<f64>,
    thresholds: &ContactThresholds,
) -> Vec<FrameBalance> {
    let mut data = Data::new(model);
    let mut polygon = SupportPolygon::default();
    let mut out = Vec::with_capacity(states.time.len());
    for (f, &t) in states.time.iter().enumerate() {
        rnea(model, &mut data, &states.q[f], &states.v[f], &states.a[f], &Environment::gravity(*gravity));
        let wrench = data.root_wrench(model);
        let mut contacts = Vec::with_capacity(model.contact_points().len());
        contact_states(model, &data.kin, &states.v[f], thresholds, &mut contacts);
        polygon.hull_mut(contacts.iter().filter(|c| c.touching).map(|c| c.position));
        out.push(FrameBalance {
            time: t,
            com: momentum(model, &data, gravity).com,
            contacts,
            balance: balance(&wrench, &polygon),
            normal_force: wrench.f.y,
        });
    }
    out
}

/// Contact phases: for every frame, which contact points touch (model order of
/// `model.contact_points()`).
#[must_use]
pub fn contact_phases(model: &Model, states: &MotionStates, thresholds: &ContactThresholds) -> Vec<Vec<bool>> {
    let mut kin = sinew_model::Data::new(model);
    let mut contacts = Vec::new();
    states
        .q
        .iter()
        .zip(&states.v)
        .map(|(q, v)| {
            sinew_model::forward_kinematics(model, &mut kin, q);
            contact_states(model, &kin, v, thresholds, &mut contacts);
            contacts.iter().map(|c| c.touching).collect()
        })
        .collect()
}
