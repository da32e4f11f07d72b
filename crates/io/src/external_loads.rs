//! OpenSim `ExternalLoads` (`.xml`) with their data file (`.mot`): measured loads such as
//! ground reaction forces, evaluated at any time inside the data.
//!
//! Each `<ExternalForce>` names the body it acts on and three identifiers: column-name prefixes
//! in the data file for the force (e.g. `ground_force_v` → `ground_force_vx`, `…vy`, `…vz`),
//! its point of application (`ground_force_p`) and a free torque (`ground_torque_`). Sinew
//! supports forces, points and torques expressed in ground, which is how force-plate data
//! comes. Between samples the data are interpolated like OpenSim's `ExternalForce` does:
//! natural cubic splines through every sample (OpenSim's `GCVSpline` of degree 3 with zero
//! error variance), or linear interpolation when there are fewer than 4 samples.
//!
//! ```no_run
//! use std::path::Path;
//!
//! let loads = sinew_io::read_external_loads(Path::new("subject01_walk1_grf.xml")).unwrap();
//! for load in loads.loads_at(1.0).unwrap() {
//!     println!("{}: F = {:?} N at {:?} m, T = {:?} N·m", load.body, load.force, load.point, load.torque);
//! }
//! ```

use std::path::{Path, PathBuf};

use roxmltree::{Document, Node};

use crate::ImportError;
use crate::storage::{Storage, read_storage};
use crate::xml::{child, children, last_component, line_of, name_of, text_of};

/// One `<ExternalForce>` of an ExternalLoads file, as written there (names trimmed; component
/// paths such as `/bodyset/calcn_r` reduced to their last part).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExternalForceSpec {
    /// The `name` attribute.
    pub name: String,
    /// The body the load acts on (`applied_to_body`).
    pub applied_to_body: String,
    /// The frame of the force and torque columns (`force_expressed_in_body`; always `ground`
    /// here, the default when the element is empty).
    pub force_expressed_in_body: String,
    /// The frame of the point columns (`point_expressed_in_body`; always `ground` here).
    pub point_expressed_in_body: String,
    /// Column prefix of the force (`force_identifier`), empty if the load has no force.
    pub force_identifier: String,
    /// Column prefix of the point of application (`point_identifier`), empty if none.
    pub point_identifier: String,
    /// Column prefix of the free torque (`torque_identifier`), empty if none.
    pub torque_identifier: String,
    /// `data_source_name` as written (informative: the ExternalLoads `datafile` supplies the
    /// data of every force, as in OpenSim).
    pub data_source_name: String,
    /// False when the force is disabled (`<isDisabled>true`, or `<appliesForce>false` in
    /// OpenSim 4); disabled forces produce no [`AppliedLoad`].
    pub enabled: bool,
}

/// How the data are interpolated between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Interpolation {
    /// Natural cubic spline through all samples (second derivative zero at both ends), as
    /// OpenSim's `ExternalForce` (linear for fewer than 4 samples, constant for 1). The default.
    #[default]
    NaturalCubic,
    /// Straight lines between neighbouring samples.
    Linear,
}

/// One load at one instant, everything in ground: a force applied at a point plus a free
/// couple. Its moment about a point c is (point − c) × force + torque.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AppliedLoad {
    /// The body the load acts on (the `applied_to_body` of its `<ExternalForce>`).
    pub body: String,
    /// Force \[N\], in ground (zero if the load has no force identifier).
    pub force: [f64; 3],
    /// Point of application \[m\], in ground (zero if the load has no force).
    pub point: [f64; 3],
    /// Free torque \[N·m\], in ground, added to the force's moment about the point (zero if the
    /// load has no torque identifier).
    pub torque: [f64; 3],
}

impl AppliedLoad {
    /// Moment of the load about point `c` (ground) \[N·m\]: (point − c) × force + torque.
    #[must_use]
    pub fn moment_about(&self, c: [f64; 3]) -> [f64; 3] {
        let r = [self.point[0] - c[0], self.point[1] - c[1], self.point[2] - c[2]];
        let f = self.force;
        [
            r[1] * f[2] - r[2] * f[1] + self.torque[0],
            r[2] * f[0] - r[0] * f[2] + self.torque[1],
            r[0] * f[1] - r[1] * f[0] + self.torque[2],
        ]
    }
}

/// Column indices (into the data's columns) of one force's x, y, z channels.
type Channels = Option<[usize; 3]>;

/// An ExternalLoads file with its data, ready to evaluate at any time in the data's range.
#[derive(Debug, Clone)]
pub struct ExternalLoads {
    name: String,
    path: PathBuf,
    data_path: PathBuf,
    forces: Vec<ExternalForceSpec>,
    channels: Vec<[Channels; 3]>,
    model_kinematics_file: Option<PathBuf>,
    lowpass_cutoff_frequency_for_load_kinematics: Option<f64>,
    data: Storage,
    /// Second derivatives of the natural cubic spline of each used column (empty for unused
    /// columns and for fewer than 4 samples).
    second_derivatives: Vec<Vec<f64>>,
    interpolation: Interpolation,
}

/// Reads an ExternalLoads `.xml` file and its `datafile` (relative to the XML file's folder).
///
/// # Errors
/// [`ImportError::Io`] for an unreadable file; otherwise as [`parse_external_loads`].
pub fn read_external_loads(path: &Path) -> Result<ExternalLoads, ImportError> {
    // Bounded: a device, a pipe or an oversized file is refused, not read forever.
    let text = crate::read_text(path, crate::MAX_INPUT_BYTES)?;
    parse_external_loads(&text, path)
}

/// Parses ExternalLoads XML text; `path` locates the data file (relative paths are taken
/// from its folder) and names the file in messages. The data file is read with
/// [`read_storage`].
///
/// # Errors
/// [`ImportError::Xml`] for malformed XML; [`ImportError::Missing`] for no `<ExternalLoads>`,
/// no (or an empty) `<datafile>`, or a force with neither force nor torque identifier;
/// [`ImportError::Unsupported`] for objects other than `<ExternalForce>`, forces or points
/// expressed in a body other than ground, or a force without a point; [`ImportError::InvalidValue`]
/// when an identifier does not select exactly 3 columns of the data file (the message names
/// the data file) or a number is malformed; the data file's own errors ([`ImportError::Io`],
/// [`ImportError::Motion`]).
pub fn parse_external_loads(text: &str, path: &Path) -> Result<ExternalLoads, ImportError> {
    let doc = Document::parse(text).map_err(|e| ImportError::Xml { path: path.to_owned(), message: e.to_string() })?;
    let cx = Cx { doc: &doc, path };
    cx.loads()
}

impl ExternalLoads {
    /// The same loads with another interpolation (the default is
    /// [`Interpolation::NaturalCubic`], as OpenSim).
    #[must_use]
    pub fn with_interpolation(mut self, interpolation: Interpolation) -> Self {
        self.interpolation = interpolation;
        self
    }

    /// The `name` attribute of `<ExternalLoads>`.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The XML file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The data file (resolved against the XML file's folder).
    #[must_use]
    pub fn data_path(&self) -> &Path {
        &self.data_path
    }

    /// The data as read (file units: N, m, N·m for force-plate files).
    #[must_use]
    pub fn data(&self) -> &Storage {
        &self.data
    }

    /// The `<ExternalForce>` entries, in file order (disabled ones included).
    #[must_use]
    pub fn forces(&self) -> &[ExternalForceSpec] {
        &self.forces
    }

    /// `external_loads_model_kinematics_file`, if given (resolved against the XML file's
    /// folder). OpenSim uses it to carry points expressed in ground into the applied bodies'
    /// frames; Sinew keeps the points in ground, which is the same when the loads are applied
    /// with the kinematics of that file. Kept for the caller; not used here.
    #[must_use]
    pub fn model_kinematics_file(&self) -> Option<&Path> {
        self.model_kinematics_file.as_deref()
    }

    /// `lowpass_cutoff_frequency_for_load_kinematics` \[Hz\], if given and non-negative (a
    /// negative value means no filtering in OpenSim). Kept for the caller; not used here.
    #[must_use]
    pub fn lowpass_cutoff_frequency_for_load_kinematics(&self) -> Option<f64> {
        self.lowpass_cutoff_frequency_for_load_kinematics
    }

    /// First and last time of the data \[s\]: [`ExternalLoads::loads_at`] accepts times in
    /// this closed range.
    #[must_use]
    pub fn time_range(&self) -> (f64, f64) {
        let t = self.data.time();
        (t[0], t[t.len() - 1])
    }

    /// The enabled loads at time `t` \[s\], in file order.
    ///
    /// # Errors
    /// [`ImportError::OutOfRange`] if `t` lies outside [`ExternalLoads::time_range`] (no
    /// extrapolation) or is not finite.
    pub fn loads_at(&self, t: f64) -> Result<Vec<AppliedLoad>, ImportError> {
        let mut out = Vec::new();
        self.loads_at_into(t, &mut out)?;
        Ok(out)
    }

    /// [`ExternalLoads::loads_at`] into a caller-provided vector, for loops: once `out` has
    /// been filled (and its body names have their capacity), later calls do not allocate.
    ///
    /// # Errors
    /// As [`ExternalLoads::loads_at`]; `out` is left unchanged then.
    pub fn loads_at_into(&self, t: f64, out: &mut Vec<AppliedLoad>) -> Result<(), ImportError> {
        let (first, last) = self.time_range();
        if !(first..=last).contains(&t) {
            return Err(ImportError::OutOfRange { path: self.data_path.clone(), time: t, first, last });
        }
        let n = self.forces.iter().filter(|f| f.enabled).count();
        out.resize_with(n, AppliedLoad::default);
        let (i, u) = self.locate(t);
        let enabled = self.forces.iter().zip(&self.channels).filter(|(f, _)| f.enabled);
        for (load, (spec, [force, point, torque])) in out.iter_mut().zip(enabled) {
            load.body.clone_from(&spec.applied_to_body);
            load.force = self.sample(*force, i, u, t);
            load.point = self.sample(*point, i, u, t);
            load.torque = self.sample(*torque, i, u, t);
        }
        Ok(())
    }

    /// The interval `[time[i], time[i+1]]` holding `t` (the last one for `t == last`) and the
    /// fraction `u ∈ [0, 1]` of the way through it; `(0, 0)` for a single sample.
    fn locate(&self, t: f64) -> (usize, f64) {
        let time = self.data.time();
        if time.len() < 2 {
            return (0, 0.0);
        }
        let i = time.partition_point(|&x| x <= t).saturating_sub(1).min(time.len() - 2);
        (i, (t - time[i]) / (time[i + 1] - time[i]))
    }

    fn sample(&self, channels: Channels, i: usize, u: f64, t: f64) -> [f64; 3] {
        let Some(cols) = channels else { return [0.0; 3] };
        cols.map(|c| self.value(c, i, u, t))
    }

    /// Column `c` at time `t` in interval `i` (fraction `u`).
    fn value(&self, c: usize, i: usize, u: f64, t: f64) -> f64 {
        let y = &self.data.columns()[c];
        if y.len() == 1 {
            return y[0];
        }
        let m = &self.second_derivatives[c];
        if self.interpolation == Interpolation::Linear || m.is_empty() {
            return y[i] + u * (y[i + 1] - y[i]);
        }
        // s(t) = a·y_i + b·y_{i+1} + ((a³ − a)·M_i + (b³ − b)·M_{i+1})·h²/6, a = 1 − b.
        let time = self.data.time();
        let h = time[i + 1] - time[i];
        let b = (t - time[i]) / h;
        let a = 1.0 - b;
        a * y[i] + b * y[i + 1] + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * h * h / 6.0
    }
}

/// Second derivatives M of the natural cubic spline through `(x, y)` (M₀ = Mₙ₋₁ = 0):
/// h_{i−1}·M_{i−1} + 2(h_{i−1} + h_i)·M_i + h_i·M_{i+1} = 6·(Δ_i − Δ_{i−1}), Δ_i the slope of
/// interval i; solved by the Thomas algorithm (the system is diagonally dominant).
fn natural_cubic_second_derivatives(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    // Forward elimination over the interior unknowns 1..n-2.
    let mut diag = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for i in 1..n - 1 {
        let h0 = x[i] - x[i - 1];
        let h1 = x[i + 1] - x[i];
        diag[i] = 2.0 * (h0 + h1);
        rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
        if i > 1 {
            let w = h0 / diag[i - 1];
            diag[i] -= w * h0;
            rhs[i] -= w * rhs[i - 1];
        }
    }
    // Back substitution.
    for i in (1..n - 1).rev() {
        let h1 = x[i + 1] - x[i];
        m[i] = (rhs[i] - h1 * m[i + 1]) / diag[i];
    }
    m
}

struct Cx<'a, 'input> {
    doc: &'a Document<'input>,
    path: &'a Path,
}

/// Child `tag` of `n`, or its OpenSim 4 socket spelling `socket_<tag>`.
fn field<'a, 'i>(n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    child(n, tag).or_else(|| child(n, &format!("socket_{tag}")))
}

impl<'a, 'input> Cx<'a, 'input> {
    fn line(&self, n: Node) -> u32 {
        line_of(self.doc, n)
    }

    fn missing(&self, n: Node, field: &str) -> ImportError {
        ImportError::Missing {
            path: self.path.to_owned(),
            line: self.line(n),
            element: n.tag_name().name().to_owned(),
            name: name_of(n),
            field: field.to_owned(),
        }
    }

    fn unsupported(&self, n: Node, name: &str, hint: &str) -> ImportError {
        ImportError::Unsupported {
            path: self.path.to_owned(),
            line: self.line(n),
            element: n.tag_name().name().to_owned(),
            name: name.to_owned(),
            hint: hint.to_owned(),
        }
    }

    fn invalid(&self, owner: Node, field: Node, text: &str, problem: &str) -> ImportError {
        ImportError::InvalidValue {
            path: self.path.to_owned(),
            line: self.line(field),
            element: owner.tag_name().name().to_owned(),
            name: name_of(owner),
            field: field.tag_name().name().to_owned(),
            text: text.to_owned(),
            problem: problem.to_owned(),
        }
    }

    /// A path from the XML, relative to the XML file's folder.
    fn resolve(&self, file: &str) -> PathBuf {
        let p = Path::new(file);
        if p.is_absolute() { p.to_owned() } else { self.path.parent().unwrap_or(Path::new("")).join(p) }
    }

    fn loads(&self) -> Result<ExternalLoads, ImportError> {
        // <OpenSimDocument><ExternalLoads>, or <ExternalLoads> alone.
        let root = self.doc.root_element();
        let loads = if root.has_tag_name("ExternalLoads") {
            root
        } else {
            child(root, "ExternalLoads").ok_or_else(|| self.missing(root, "ExternalLoads"))?
        };

        // The data file.
        let datafile = child(loads, "datafile").ok_or_else(|| self.missing(loads, "datafile"))?;
        if text_of(datafile).is_empty() {
            return Err(self.missing(loads, "datafile (it is empty)"));
        }
        let data_path = self.resolve(text_of(datafile));
        let data = read_storage(&data_path)?;

        // Optional kinematics for the loads (kept, not used).
        let model_kinematics_file = child(loads, "external_loads_model_kinematics_file")
            .map(text_of)
            .filter(|f| !f.is_empty() && *f != "Unassigned")
            .map(|f| self.resolve(f));
        let lowpass_cutoff_frequency_for_load_kinematics =
            match child(loads, "lowpass_cutoff_frequency_for_load_kinematics") {
                None => None,
                Some(f) => match text_of(f).parse::<f64>() {
                    Ok(v) if v.is_finite() => (v >= 0.0).then_some(v),
                    _ => return Err(self.invalid(loads, f, text_of(f), "expected a number [Hz]")),
                },
            };

        // The forces.
        let objects = child(loads, "objects").ok_or_else(|| self.missing(loads, "objects"))?;
        let mut forces = Vec::new();
        let mut channels = Vec::new();
        for f in children(objects) {
            if !f.has_tag_name("ExternalForce") {
                return Err(self.unsupported(
                    f,
                    &name_of(f),
                    "ExternalLoads may hold only <ExternalForce> objects (as in OpenSim 4)",
                ));
            }
            let spec = self.force(f)?;
            channels.push([
                self.columns(f, "force_identifier", &spec.force_identifier, &data, &data_path)?,
                self.columns(f, "point_identifier", &spec.point_identifier, &data, &data_path)?,
                self.columns(f, "torque_identifier", &spec.torque_identifier, &data, &data_path)?,
            ]);
            forces.push(spec);
        }

        // Natural cubic splines of the used columns (OpenSim: GCVSpline degree 3 for ≥ 4 samples).
        let mut second_derivatives = vec![Vec::new(); data.ncolumns()];
        if data.nrows() >= 4 {
            for c in channels.iter().flatten().flatten().flatten() {
                if second_derivatives[*c].is_empty() {
                    second_derivatives[*c] = natural_cubic_second_derivatives(data.time(), &data.columns()[*c]);
                }
            }
        }

        Ok(ExternalLoads {
            name: name_of(loads),
            path: self.path.to_owned(),
            data_path,
            forces,
            channels,
            model_kinematics_file,
            lowpass_cutoff_frequency_for_load_kinematics,
            data,
            second_derivatives,
            interpolation: Interpolation::default(),
        })
    }

    fn force(&self, f: Node) -> Result<ExternalForceSpec, ImportError> {
        let name = name_of(f);
        let text = |tag: &str| field(f, tag).map(|n| last_component(text_of(n)).to_owned()).unwrap_or_default();
        let flag = |tag: &str| -> Result<Option<bool>, ImportError> {
            match child(f, tag) {
                None => Ok(None),
                Some(n) => match text_of(n) {
                    "true" | "1" => Ok(Some(true)),
                    "false" | "0" => Ok(Some(false)),
                    other => Err(self.invalid(f, n, other, "expected true or false")),
                },
            }
        };
        let enabled = !flag("isDisabled")?.unwrap_or(false) && flag("appliesForce")?.unwrap_or(true);

        let applied_to_body = text("applied_to_body");
        if applied_to_body.is_empty() {
            return Err(self.missing(f, "applied_to_body"));
        }
        // Frames: only ground (the default when empty) is supported.
        let force_expressed_in_body = self.ground_frame(f, "force_expressed_in_body", &name)?;
        let point_expressed_in_body = self.ground_frame(f, "point_expressed_in_body", &name)?;

        let force_identifier = text("force_identifier");
        let point_identifier = text("point_identifier");
        let torque_identifier = text("torque_identifier");
        if force_identifier.is_empty() && torque_identifier.is_empty() {
            return Err(self.missing(f, "force_identifier or torque_identifier"));
        }
        if !force_identifier.is_empty() && point_identifier.is_empty() {
            let n = field(f, "point_identifier").unwrap_or(f);
            return Err(self.unsupported(
                n,
                &name,
                "a force without a point_identifier acts at the body origin, which needs the model's \
                 kinematics; give the point of application in ground",
            ));
        }
        Ok(ExternalForceSpec {
            name,
            applied_to_body,
            force_expressed_in_body,
            point_expressed_in_body,
            force_identifier,
            point_identifier,
            torque_identifier,
            data_source_name: text("data_source_name"),
            enabled,
        })
    }

    /// The frame named by child `tag` of force `f`: `ground` (also when empty or absent), or an
    /// [`ImportError::Unsupported`] naming the element.
    fn ground_frame(&self, f: Node, tag: &str, name: &str) -> Result<String, ImportError> {
        let Some(n) = field(f, tag) else { return Ok("ground".to_owned()) };
        match last_component(text_of(n)) {
            "" | "ground" => Ok("ground".to_owned()),
            frame => Err(self.unsupported(
                n,
                name,
                &format!(
                    "`{frame}`: Sinew reads loads expressed in ground only (force-plate data); \
                     re-express the data in ground"
                ),
            )),
        }
    }

    /// The three data columns whose labels start with `identifier` (OpenSim's rule), in file
    /// order; `None` for an empty identifier.
    fn columns(
        &self,
        f: Node,
        tag: &str,
        identifier: &str,
        data: &Storage,
        data_path: &Path,
    ) -> Result<Channels, ImportError> {
        if identifier.is_empty() {
            return Ok(None);
        }
        let found: Vec<usize> =
            data.labels().iter().enumerate().filter(|(_, l)| l.starts_with(identifier)).map(|(j, _)| j).collect();
        match found.as_slice() {
            &[x, y, z] => Ok(Some([x, y, z])),
            _ => {
                let file = data_path
                    .file_name()
                    .map_or_else(|| data_path.display().to_string(), |f| f.to_string_lossy().into_owned());
                let field = field(f, tag).unwrap_or(f);
                Err(self.invalid(
                    f,
                    field,
                    identifier,
                    &format!(
                        "{} column(s) of the data file {file} start with `{identifier}`; expected exactly 3 (x, y, z)",
                        found.len()
                    ),
                ))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_cubic_reproduces_cubic_free_data() {
        // A straight line and a parabola-free case: M = 0 for linear data.
        let x = [0.0, 0.3, 0.5, 1.2, 2.0];
        let y: Vec<f64> = x.iter().map(|t| 2.0 * t - 1.0).collect();
        assert!(natural_cubic_second_derivatives(&x, &y).iter().all(|m| m.abs() < 1e-12));
        // Interpolates and has zero end curvature on curved data.
        let y: Vec<f64> = x.iter().map(|t: &f64| t.sin()).collect();
        let m = natural_cubic_second_derivatives(&x, &y);
        assert_eq!((m[0], m[4]), (0.0, 0.0));
        // Second-derivative continuity at an interior knot from the one-sided formulas.
        let i = 2;
        let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
        let left = (y[i] - y[i - 1]) / h0 + h0 * (2.0 * m[i] + m[i - 1]) / 6.0;
        let right = (y[i + 1] - y[i]) / h1 - h1 * (2.0 * m[i] + m[i + 1]) / 6.0;
        assert!((left - right).abs() < 1e-12, "slope continuity {left} vs {right}");
    }

    #[test]
    fn moment_about_adds_the_free_torque() {
        let l =
            AppliedLoad { body: "b".into(), force: [0.0, 10.0, 0.0], point: [1.0, 0.0, 0.0], torque: [0.0, 0.5, 0.0] };
        assert_eq!(l.moment_about([0.0; 3]), [0.0, 0.5, 10.0]);
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const MOT: &str = "grf\nversion=1\nnRows=5\nnColumns=10\nendheader\n\
        time\tf_vx\tf_vy\tf_vz\tf_px\tf_py\tf_pz\tt_x\tt_y\tt_z\n\
        0\t0\t100\t0\t0.1\t0\t0.2\t0\t1\t0\n\
        0.1\t1\t110\t0\t0.1\t0\t0.2\t0\t2\t0\n\
        0.2\t2\t130\t0\t0.1\t0\t0.2\t0\t3\t0\n\
        0.3\t3\t120\t0\t0.1\t0\t0.2\t0\t4\t0\n\
        0.4\t4\t100\t0\t0.1\t0\t0.2\t0\t5\t0\n";

    fn xml(body_frame: &str, force_id: &str, datafile: &str) -> String {
        format!(
            "<?xml version=\"1.0\"?>\n<OpenSimDocument Version=\"40000\">\n<ExternalLoads name=\"L\">\n<objects>\n\
             <ExternalForce name=\"right\">\n<applied_to_body>calcn_r</applied_to_body>\n\
             <force_expressed_in_body>{body_frame}</force_expressed_in_body>\n\
             <point_expressed_in_body>ground</point_expressed_in_body>\n\
             <force_identifier>{force_id}</force_identifier>\n<point_identifier>f_p</point_identifier>\n\
             <torque_identifier>t_</torque_identifier>\n</ExternalForce>\n</objects>\n\
             {datafile}\n</ExternalLoads>\n</OpenSimDocument>\n"
        )
    }

    #[test]
    fn reads_evaluates_and_reports_errors() {
        let dir = std::env::temp_dir().join(format!("sinew_loads_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write(&dir, "grf.mot", MOT);
        let ok = write(&dir, "ok.xml", &xml("ground", "f_v", "<datafile> grf.mot </datafile>"));
        let loads = read_external_loads(&ok).unwrap();
        assert_eq!(loads.forces().len(), 1);
        assert_eq!(loads.time_range(), (0.0, 0.4));
        // At samples the values are exact; linear data (vx, torque y) stay linear.
        let l = &loads.loads_at(0.2).unwrap()[0];
        assert_eq!(l.body, "calcn_r");
        assert!((l.force[1] - 130.0).abs() < 1e-12);
        let l = &loads.loads_at(0.25).unwrap()[0];
        assert!((l.force[0] - 2.5).abs() < 1e-12 && (l.torque[1] - 3.5).abs() < 1e-12, "{l:?}");
        assert_eq!(l.point, [0.1, 0.0, 0.2]);
        // Out of range, and the no-allocation variant keeps `out` on error.
        let mut out = loads.loads_at(0.0).unwrap();
        assert!(matches!(loads.loads_at_into(0.41, &mut out), Err(ImportError::OutOfRange { .. })));
        assert_eq!(out.len(), 1);
        let lin = loads.clone().with_interpolation(Interpolation::Linear);
        assert!((lin.loads_at(0.15).unwrap()[0].force[1] - 120.0).abs() < 1e-12);

        // Errors name the element and the data file.
        let e = read_external_loads(&write(&dir, "b1.xml", &xml("calcn_r", "f_v", "<datafile>grf.mot</datafile>")))
            .unwrap_err();
        assert!(
            matches!(&e, ImportError::Unsupported { element, line: 7, .. } if element == "force_expressed_in_body"),
            "{e}"
        );
        let e = read_external_loads(&write(&dir, "b2.xml", &xml("ground", "f_w", "<datafile>grf.mot</datafile>")))
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("f_w") && msg.contains("grf.mot") && msg.contains("line 9"), "{msg}");
        let e = read_external_loads(&write(&dir, "b3.xml", &xml("ground", "f_v", ""))).unwrap_err();
        assert!(matches!(&e, ImportError::Missing { field, .. } if field == "datafile"), "{e}");
        let e = read_external_loads(&write(&dir, "b4.xml", &xml("ground", "f_v", "<datafile>none.mot</datafile>")))
            .unwrap_err();
        assert!(matches!(&e, ImportError::Io { path, .. } if path.ends_with("none.mot")), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
