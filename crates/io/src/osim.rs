//! OpenSim `.osim` (format 4.x) import into a [`ModelSpec`].
//!
//! Supported: bodies (mass, mass centre, inertia), `CustomJoint`s with their offset frames and
//! six transform axes (`Constant`, `LinearFunction`, `SimmSpline`, `MultiplierFunction`),
//! OpenSim's fixed-layout joints (`PinJoint`, `SliderJoint`, `UniversalJoint`, `GimbalJoint`,
//! `BallJoint`, `FreeJoint`, `WeldJoint`) as the custom joints that move the same way,
//! coordinates, `Thelen2003Muscle`s, `DeGrooteFregly2016Muscle`s and
//! `Millard2012EquilibriumMuscle`s (parameters; De Groote–Fregly curves, said in the notes) with
//! `PathPoint`, `ConditionalPathPoint` and `MovingPathPoint`, `CoordinateActuator`s, and the
//! force set's muscle groups. A coordinate
//! that no muscle spans and no actuator drives gets an ideal torque actuator
//! ([`ModelSpec::drive_unmuscled_coordinates`], said in the notes). Visual geometry, markers and empty
//! sets are ignored (listed in [`OsimImport::notes`]). Anything else that would change the
//! physics — other joint or muscle types, wrap objects, constraints, other functions — is an
//! [`ImportError::Unsupported`] naming the element, its name and line.

use std::path::{Path, PathBuf};

use roxmltree::{Document, Node};
use sinew_model::spec::{
    ActuatorSpec, BodySpec, CoordinateSpec, CouplerSpec, GROUND, JointSpec, ModelSpec, MotionType, MovingComponent,
    MuscleGroupSpec, MuscleSpec, OffsetFrameSpec, PathPointKind, PathPointSpec, PathWrapSpec, ThelenParams,
    TransformAxisSpec, WrapObjectSpec, WrapShapeSpec,
};
use sinew_model::{CurveFamily, FunctionSpec};

use crate::ImportError;
use crate::xml::{child, children, last_component, line_of, name_of, text_of};

/// The result of an import: the model and what was deliberately left out.
#[derive(Debug, Clone)]
pub struct OsimImport {
    /// The imported model (groups include Sinew's standard ones).
    pub spec: ModelSpec,
    /// Human-readable notes on ignored content (geometry, markers, ...).
    pub notes: Vec<String>,
}

/// Reads and imports an `.osim` file.
///
/// # Errors
/// [`ImportError`] naming the file, line and element.
pub fn read_osim(path: &Path) -> Result<OsimImport, ImportError> {
    // Bounded: a device, a pipe or an oversized file is refused, not read forever.
    let text = crate::read_text(path, crate::MAX_INPUT_BYTES)?;
    parse_osim(&text, path)
}

/// Imports `.osim` text; `path` is used in messages and provenance.
///
/// # Errors
/// [`ImportError`] naming the file, line and element.
pub fn parse_osim(text: &str, path: &Path) -> Result<OsimImport, ImportError> {
    let doc = Document::parse(text).map_err(|e| ImportError::Xml { path: path.to_owned(), message: e.to_string() })?;
    let version: u32 = doc.root_element().attribute("Version").and_then(|v| v.trim().parse().ok()).unwrap_or(0);
    let cx = Cx { doc: &doc, path: path.to_owned(), legacy: (LEGACY_VERSION..40000).contains(&version) };
    cx.model()
}

/// The oldest document version read (OpenSim 3.x's layout: each body holds the joint to its
/// parent; path points and coordinates are named by element, not by socket).
const LEGACY_VERSION: u32 = 20303;

struct Cx<'a, 'input> {
    doc: &'a Document<'input>,
    path: PathBuf,
    /// The file is in OpenSim 3.x's layout.
    legacy: bool,
}

impl<'a, 'input> Cx<'a, 'input> {
    fn line(&self, n: Node) -> u32 {
        line_of(self.doc, n)
    }

    fn missing(&self, n: Node, field: &str) -> ImportError {
        ImportError::Missing {
            path: self.path.clone(),
            line: self.line(n),
            element: n.tag_name().name().to_owned(),
            name: name_of(n),
            field: field.to_owned(),
        }
    }

    fn unsupported(&self, n: Node, hint: &str) -> ImportError {
        ImportError::Unsupported {
            path: self.path.clone(),
            line: self.line(n),
            element: n.tag_name().name().to_owned(),
            name: name_of(n),
            hint: hint.to_owned(),
        }
    }

    fn invalid(&self, owner: Node, field: Node, text: &str, problem: &str) -> ImportError {
        ImportError::InvalidValue {
            path: self.path.clone(),
            line: self.line(field),
            element: owner.tag_name().name().to_owned(),
            name: name_of(owner),
            field: field.tag_name().name().to_owned(),
            text: text.to_owned(),
            problem: problem.to_owned(),
        }
    }

    fn required(&self, n: Node<'a, 'input>, tag: &str) -> Result<Node<'a, 'input>, ImportError> {
        child(n, tag).ok_or_else(|| self.missing(n, tag))
    }

    /// Whitespace-separated finite numbers from child `<tag>` of `owner`.
    fn numbers(&self, owner: Node, tag: &str) -> Result<Vec<f64>, ImportError> {
        let field = child(owner, tag).ok_or_else(|| self.missing(owner, tag))?;
        self.numbers_of(owner, field)
    }

    fn numbers_of(&self, owner: Node, field: Node) -> Result<Vec<f64>, ImportError> {
        let text = text_of(field);
        text.split_whitespace()
            .map(|tok| match tok.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(self.invalid(owner, field, tok, "NaN or infinite value")),
                Err(_) => Err(self.invalid(owner, field, tok, "not a number")),
            })
            .collect()
    }

    fn fixed<const N: usize>(&self, owner: Node, tag: &str) -> Result<[f64; N], ImportError> {
        let field = child(owner, tag).ok_or_else(|| self.missing(owner, tag))?;
        let v = self.numbers_of(owner, field)?;
        v.as_slice().try_into().map_err(|_| {
            self.invalid(owner, field, text_of(field), &format!("expected {N} numbers, found {}", v.len()))
        })
    }

    fn scalar(&self, owner: Node, tag: &str) -> Result<f64, ImportError> {
        Ok(self.fixed::<1>(owner, tag)?[0])
    }

    fn scalar_or(&self, owner: Node, tag: &str, default: f64) -> Result<f64, ImportError> {
        if child(owner, tag).is_some() { self.scalar(owner, tag) } else { Ok(default) }
    }

    /// A control bound: a number, or ±infinity (OpenSim writes `Inf`, `-Inf`, `infinity`).
    fn bound_or(&self, owner: Node, tag: &str, default: f64) -> Result<f64, ImportError> {
        let Some(field) = child(owner, tag) else { return Ok(default) };
        let tok = text_of(field).trim();
        match tok.parse::<f64>() {
            Ok(v) if !v.is_nan() => Ok(v),
            _ => Err(self.invalid(owner, field, tok, "not a number or ±infinity")),
        }
    }

    /// A force's `appliesForce` (OpenSim 3.x: not `isDisabled`).
    fn applies_force(&self, m: Node) -> Result<bool, ImportError> {
        if self.legacy && child(m, "isDisabled").is_some() {
            return Ok(!self.boolean(m, "isDisabled", false)?);
        }
        self.boolean(m, "appliesForce", true)
    }

    fn boolean(&self, owner: Node, tag: &str, default: bool) -> Result<bool, ImportError> {
        match child(owner, tag) {
            None => Ok(default),
            Some(f) => match text_of(f) {
                "true" | "1" => Ok(true),
                "false" | "0" => Ok(false),
                other => Err(self.invalid(owner, f, other, "expected true or false")),
            },
        }
    }

    fn empty_set_or(
        &self,
        set: Option<Node>,
        hint: &str,
        notes: &mut Vec<String>,
        ignore: bool,
    ) -> Result<(), ImportError> {
        let Some(set) = set else { return Ok(()) };
        if let Some(objects) = child(set, "objects")
            && let Some(first) = children(objects).next()
        {
            if ignore {
                notes.push(format!(
                    "ignored {} element(s) of <{}> (first: <{}> `{}`, line {}): {hint}",
                    children(objects).count(),
                    set.tag_name().name(),
                    first.tag_name().name(),
                    name_of(first),
                    self.line(first)
                ));
            } else {
                return Err(self.unsupported(first, hint));
            }
        }
        Ok(())
    }

    fn model(&self) -> Result<OsimImport, ImportError> {
        let root = self.doc.root_element();
        if !root.has_tag_name("OpenSimDocument") {
            return Err(self.unsupported(root, "an .osim file starts with <OpenSimDocument>"));
        }
        let version: u32 = root.attribute("Version").and_then(|v| v.trim().parse().ok()).unwrap_or(0);
        if version < LEGACY_VERSION {
            return Err(self.unsupported(
                root,
                &format!("OpenSim document version {version}: Sinew reads OpenSim 3.x (Version >= {LEGACY_VERSION}) and 4.x files; open and re-save the model in OpenSim 4"),
            ));
        }
        let model = self.required(root, "Model")?;
        let mut notes = Vec::new();
        if self.legacy {
            notes.push(format!(
                "read in OpenSim 3.x's layout (Version {version}: joints inside bodies), as OpenSim 4 converts it"
            ));
        }
        for (tag, expected) in [("length_units", "meters"), ("force_units", "N")] {
            if let Some(u) = child(model, tag)
                && text_of(u) != expected
            {
                return Err(self.invalid(model, u, text_of(u), &format!("Sinew needs {expected}")));
            }
        }
        let gravity =
            if child(model, "gravity").is_some() { self.fixed::<3>(model, "gravity")? } else { [0.0, -9.80665, 0.0] };
        let credits = child(model, "credits").map(|n| text_of(n).to_owned()).unwrap_or_default();

        // Sets that change the physics must be empty; others are noted.
        self.empty_set_or(child(model, "MarkerSet"), "markers are not used by Sinew", &mut notes, true)?;
        self.empty_set_or(
            child(model, "ContactGeometrySet"),
            "contact geometry is not used (Sinew has its own foot contact points)",
            &mut notes,
            true,
        )?;
        self.empty_set_or(child(model, "ControllerSet"), "controllers are not used", &mut notes, true)?;
        self.empty_set_or(child(model, "ProbeSet"), "probes are not used", &mut notes, true)?;
        self.empty_set_or(child(model, "ComponentSet"), "components are not supported", &mut notes, false)?;

        let bodies = self.bodies(model)?;
        let joints = self.joints(model, &bodies, &mut notes)?;
        let wrap_objects = self.wrap_objects(model)?;
        let (muscles, groups, actuators) = self.forces(model, &bodies, &joints, &wrap_objects, &mut notes)?;
        let couplers = self.constraints(model, &joints, &mut notes)?;
        if !wrap_objects.is_empty() {
            notes.push(format!(
                "{} wrap object(s) ({}) on {} muscle path(s)",
                wrap_objects.len(),
                wrap_kinds(&wrap_objects),
                muscles.iter().filter(|m| !m.wraps.is_empty()).count()
            ));
        }
        let mut spec = ModelSpec {
            name: root.children().find(|n| n.has_tag_name("Model")).map(name_of).unwrap_or_default(),
            credits,
            source: format!(
                "imported from {} by sinew-io",
                self.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()
            ),
            gravity,
            bodies,
            joints,
            muscles,
            groups,
            contact_points: Vec::new(),
            actuators,
            couplers,
            wrap_objects,
            wrap_tangents: sinew_model::spec::WrapTangents::OpenSim,
        };
        spec.add_standard_groups();
        let driven = spec.drive_unmuscled_coordinates();
        if !driven.is_empty() {
            notes.push(format!(
                "no muscle spans {}: each is driven by an ideal torque actuator (optimal force {} N·m, \
                 controls ±1, as Hamner 2010 drives its running model's arms)",
                driven.join(", "),
                sinew_model::spec::UNMUSCLED_ACTUATOR_OPTIMAL_FORCE
            ));
        }
        if spec.add_gait2392_foot_contacts() {
            notes.push(
                "added Sinew's foot contact points (heel, metatarsal heads, toe tip) for the gait2392 feet".to_owned(),
            );
        }
        spec.compile().map_err(|source| ImportError::Model { path: self.path.clone(), source })?;
        Ok(OsimImport { spec, notes })
    }

    fn bodies(&self, model: Node) -> Result<Vec<BodySpec>, ImportError> {
        let set = self.required(model, "BodySet")?;
        let objects = self.required(set, "objects")?;
        let mut out = Vec::new();
        for b in children(objects) {
            if !b.has_tag_name("Body") {
                return Err(self.unsupported(b, "the body set may hold only <Body>"));
            }
            if self.legacy && name_of(b) == GROUND {
                // OpenSim 3.x lists ground as a body (with an empty joint).
                continue;
            }
            let inertia = if child(b, "inertia").is_none() && child(b, "inertia_xx").is_some() {
                // OpenSim 3.x: six fields.
                let mut v = [0.0; 6];
                for (k, tag) in ["inertia_xx", "inertia_yy", "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz"]
                    .iter()
                    .enumerate()
                {
                    v[k] = self.scalar(b, tag)?;
                }
                v
            } else {
                let field = self.required(b, "inertia")?;
                let v = self.numbers_of(b, field)?;
                match v.len() {
                    6 => [v[0], v[1], v[2], v[3], v[4], v[5]],
                    3 => [v[0], v[1], v[2], 0.0, 0.0, 0.0],
                    n => {
                        return Err(self.invalid(
                            b,
                            field,
                            text_of(field),
                            &format!("expected 6 numbers [Ixx Iyy Izz Ixy Ixz Iyz], found {n}"),
                        ));
                    }
                }
            };
            let name = name_of(b);
            if name.is_empty() {
                return Err(self.missing(b, "name attribute"));
            }
            out.push(BodySpec {
                name,
                mass: self.scalar(b, "mass")?,
                mass_center: self.fixed::<3>(b, "mass_center")?,
                inertia,
            });
        }
        Ok(out)
    }

    /// Resolves a frame reference (`/bodyset/femur_r`, `/ground`, or a joint-local offset frame).
    fn resolve_frame(
        &self,
        owner: Node,
        socket: &str,
        locals: &[(String, OffsetFrameSpec)],
        bodies: &[BodySpec],
    ) -> Result<OffsetFrameSpec, ImportError> {
        let field = self.required(owner, socket)?;
        let target = text_of(field);
        let last = last_component(target);
        if let Some((_, f)) = locals.iter().find(|(n, _)| n == last) {
            return Ok(f.clone());
        }
        if last == GROUND || bodies.iter().any(|b| b.name == last) {
            return Ok(OffsetFrameSpec { body: last.to_owned(), translation: [0.0; 3], orientation: [0.0; 3] });
        }
        Err(ImportError::UnknownReference {
            path: self.path.clone(),
            line: self.line(field),
            element: owner.tag_name().name().to_owned(),
            name: name_of(owner),
            kind: "frame or body",
            target: target.to_owned(),
        })
    }

    /// The element naming what a 4.x socket names, in this file's layout (OpenSim 3.x: a path
    /// point's `body`, a conditional point's `coordinate`, a moving point's `x_coordinate`).
    fn socket<'s>(&self, socket: &'s str) -> &'s str {
        match (self.legacy, socket) {
            (true, "socket_parent_frame") => "body",
            (true, s) => s.strip_prefix("socket_").unwrap_or(s),
            (false, s) => s,
        }
    }

    fn body_ref(&self, owner: Node, socket: &str, bodies: &[BodySpec]) -> Result<String, ImportError> {
        let field = self.required(owner, self.socket(socket))?;
        let target = text_of(field);
        let last = last_component(target);
        if last == GROUND || bodies.iter().any(|b| b.name == last) {
            Ok(last.to_owned())
        } else {
            Err(ImportError::UnknownReference {
                path: self.path.clone(),
                line: self.line(field),
                element: owner.tag_name().name().to_owned(),
                name: name_of(owner),
                kind: "body",
                target: target.to_owned(),
            })
        }
    }

    fn joints(&self, model: Node, bodies: &[BodySpec], notes: &mut Vec<String>) -> Result<Vec<JointSpec>, ImportError> {
        let mut listed = Vec::new();
        if self.legacy {
            // OpenSim 3.x: each body's <Joint> holds the joint to its parent (ground's is empty).
            for b in children(self.required(self.required(model, "BodySet")?, "objects")?) {
                if let Some(j) = child(b, "Joint").and_then(|holder| children(holder).next()) {
                    listed.push(j);
                }
            }
        } else {
            listed.extend(children(self.required(self.required(model, "JointSet")?, "objects")?));
        }
        let mut out = Vec::new();
        let mut euler = Vec::new();
        for j in listed {
            let kind = j.tag_name().name();
            let joint = if kind == "CustomJoint" {
                self.custom_joint(j, bodies)?
            } else if let Some(layout) = JointLayout::of(kind) {
                if matches!(kind, "BallJoint" | "FreeJoint") {
                    euler.push(name_of(j));
                }
                self.fixed_joint(j, kind, &layout, bodies)?
            } else {
                return Err(self.unsupported(j, SUPPORTED_JOINTS));
            };
            out.push(joint);
        }
        if !euler.is_empty() {
            notes.push(format!(
                "ball and free joints ({}) are read with OpenSim's coordinates, body-fixed X-Y-Z angles: \
                 their second angle must stay away from ±90° (gimbal lock)",
                euler.join(", ")
            ));
        }
        Ok(out)
    }

    /// A joint's offset frames (`<frames>`), its parent and child frames.
    fn joint_frames(&self, j: Node, bodies: &[BodySpec]) -> Result<(OffsetFrameSpec, OffsetFrameSpec), ImportError> {
        if self.legacy {
            // OpenSim 3.x: the frames are given in the parent body and in this (the child) body.
            if self.boolean(j, "reverse", false)? {
                return Err(self.unsupported(j, "a reversed joint (OpenSim 3.x `reverse`) is not supported"));
            }
            let parent = OffsetFrameSpec {
                body: self.body_ref(j, "parent_body", bodies)?,
                translation: self.fixed::<3>(j, "location_in_parent")?,
                orientation: self.fixed::<3>(j, "orientation_in_parent")?,
            };
            let body = j.ancestors().find(|n| n.has_tag_name("Body")).map(name_of).unwrap_or_default();
            let child_frame = OffsetFrameSpec {
                body,
                translation: self.fixed::<3>(j, "location")?,
                orientation: self.fixed::<3>(j, "orientation")?,
            };
            return Ok((parent, child_frame));
        }
        let mut locals = Vec::new();
        if let Some(frames) = child(j, "frames") {
            for f in children(frames) {
                if !f.has_tag_name("PhysicalOffsetFrame") {
                    return Err(self.unsupported(f, "joint frames must be PhysicalOffsetFrame"));
                }
                let body = self.body_ref(f, "socket_parent", bodies)?;
                locals.push((
                    name_of(f),
                    OffsetFrameSpec {
                        body,
                        translation: self.fixed::<3>(f, "translation")?,
                        orientation: self.fixed::<3>(f, "orientation")?,
                    },
                ));
            }
        }
        let parent = self.resolve_frame(j, "socket_parent_frame", &locals, bodies)?;
        let child_frame = self.resolve_frame(j, "socket_child_frame", &locals, bodies)?;
        Ok((parent, child_frame))
    }

    /// A joint's `<coordinates>` (all rotational here; a custom joint's motion types follow
    /// from the axes they drive).
    fn joint_coordinates(&self, j: Node) -> Result<Vec<CoordinateSpec>, ImportError> {
        let mut coordinates = Vec::new();
        // OpenSim 3.x: <CoordinateSet><objects>.
        let set = if self.legacy {
            child(j, "CoordinateSet").and_then(|s| child(s, "objects"))
        } else {
            child(j, "coordinates")
        };
        if let Some(cs) = set {
            for c in children(cs) {
                if !c.has_tag_name("Coordinate") {
                    return Err(self.unsupported(c, "expected <Coordinate>"));
                }
                if self.boolean(c, "prescribed", false)? {
                    return Err(self.unsupported(c, "prescribed coordinates are not supported"));
                }
                // OpenSim writes no <range> when it is its default.
                let range =
                    if child(c, "range").is_some() { self.fixed::<2>(c, "range")? } else { OPENSIM_DEFAULT_RANGE };
                coordinates.push(CoordinateSpec {
                    name: name_of(c),
                    motion_type: MotionType::Rotational,
                    range,
                    default_value: self.scalar_or(c, "default_value", 0.0)?,
                    default_speed: self.scalar_or(c, "default_speed_value", 0.0)?,
                    clamped: self.boolean(c, "clamped", false)?,
                    locked: self.boolean(c, "locked", false)?,
                });
            }
        }
        Ok(coordinates)
    }

    /// One of OpenSim's joints of fixed layout (`PinJoint`, `SliderJoint`, ...), as the custom
    /// joint that moves the same way: its coordinates drive the layout's axes one to one.
    fn fixed_joint(
        &self,
        j: Node,
        kind: &str,
        layout: &JointLayout,
        bodies: &[BodySpec],
    ) -> Result<JointSpec, ImportError> {
        let (parent, child_frame) = self.joint_frames(j, bodies)?;
        let mut coordinates = self.joint_coordinates(j)?;
        let needed = layout.driven.iter().flatten().count();
        if coordinates.len() != needed {
            return Err(self.unsupported(
                j,
                &format!("a {kind} has {needed} coordinate(s), this one lists {}", coordinates.len()),
            ));
        }
        let axes = std::array::from_fn(|i| {
            let axis = LAYOUT_AXES[i % 3];
            match layout.driven[i] {
                Some(k) => {
                    if i >= 3 {
                        coordinates[k].motion_type = MotionType::Translational;
                    }
                    TransformAxisSpec {
                        axis,
                        coordinate: Some(coordinates[k].name.clone()),
                        function: FunctionSpec::Linear { slope: 1.0, intercept: 0.0 },
                    }
                }
                None => TransformAxisSpec { axis, coordinate: None, function: FunctionSpec::Constant { value: 0.0 } },
            }
        });
        Ok(JointSpec { name: name_of(j), parent, child: child_frame, coordinates, axes })
    }

    fn custom_joint(&self, j: Node, bodies: &[BodySpec]) -> Result<JointSpec, ImportError> {
        let name = name_of(j);
        let (parent, child_frame) = self.joint_frames(j, bodies)?;
        // Coordinates (motion type decided by the axes they drive, as OpenSim 4 does).
        let mut coordinates = self.joint_coordinates(j)?;
        // Spatial transform.
        let st = self.required(j, "SpatialTransform")?;
        let names = ["rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3"];
        let mut axes = Vec::with_capacity(6);
        // A coordinate is translational only if it drives translations and no rotation.
        let (mut rotational, mut translational) = (Vec::new(), Vec::new());
        for (i, axis_name) in names.iter().enumerate() {
            let ta = children(st)
                .find(|n| n.has_tag_name("TransformAxis") && n.attribute("name") == Some(axis_name))
                .ok_or_else(|| self.missing(st, &format!("TransformAxis name=\"{axis_name}\"")))?;
            let axis = self.fixed::<3>(ta, "axis")?;
            let coords: Vec<&str> =
                child(ta, "coordinates").map(|n| text_of(n).split_whitespace().collect()).unwrap_or_default();
            if coords.len() > 1 {
                return Err(self.unsupported(ta, "a transform axis driven by several coordinates is not supported"));
            }
            let coordinate = coords.first().map(|s| (*s).to_owned());
            if let Some(cn) = &coordinate {
                match coordinates.iter().position(|c| &c.name == cn) {
                    Some(k) if i >= 3 => translational.push(k),
                    Some(k) => rotational.push(k),
                    None => {
                        return Err(ImportError::UnknownReference {
                            path: self.path.clone(),
                            line: self.line(ta),
                            element: "TransformAxis".to_owned(),
                            name: format!("{name}/{axis_name}"),
                            kind: "coordinate of this joint",
                            target: cn.clone(),
                        });
                    }
                }
            }
            let function = match children(ta).find(|n| !matches!(n.tag_name().name(), "coordinates" | "axis")) {
                // OpenSim 3.x wraps the function in <function>.
                Some(f) if f.has_tag_name("function") => self.function_child(ta, "function")?,
                Some(f) => self.function(ta, f)?,
                None => FunctionSpec::Constant { value: 0.0 },
            };
            axes.push(TransformAxisSpec { axis, coordinate, function });
        }
        for k in translational {
            if !rotational.contains(&k) {
                coordinates[k].motion_type = MotionType::Translational;
            }
        }
        let axes: [TransformAxisSpec; 6] = axes.try_into().expect("six axes");
        Ok(JointSpec { name, parent, child: child_frame, coordinates, axes })
    }

    /// A function element (`<LinearFunction>`, `<SimmSpline>`, ...); `owner` for messages.
    fn function(&self, owner: Node, f: Node) -> Result<FunctionSpec, ImportError> {
        match f.tag_name().name() {
            "Constant" => Ok(FunctionSpec::Constant { value: self.scalar(f, "value")? }),
            "LinearFunction" => {
                let c = self.fixed::<2>(f, "coefficients")?;
                Ok(FunctionSpec::Linear { slope: c[0], intercept: c[1] })
            }
            "SimmSpline" => {
                let x = self.numbers(f, "x")?;
                let y = self.numbers(f, "y")?;
                if x.len() != y.len() || x.len() < 2 || x.windows(2).any(|w| w[1] <= w[0]) {
                    let field = self.required(f, "x")?;
                    return Err(self.invalid(f, field, text_of(field), &format!(
                        "a SimmSpline needs at least 2 strictly increasing x values and as many y values ({} x, {} y)",
                        x.len(),
                        y.len()
                    )));
                }
                Ok(FunctionSpec::SimmSpline { x, y })
            }
            "PolynomialFunction" => Ok(FunctionSpec::Polynomial { coefficients: self.numbers(f, "coefficients")? }),
            "MultiplierFunction" => {
                let scale = self.scalar(f, "scale")?;
                let wrapper = self.required(f, "function")?;
                let inner = children(wrapper).next().ok_or_else(|| self.missing(wrapper, "function element"))?;
                Ok(FunctionSpec::Multiplier { scale, function: Box::new(self.function(owner, inner)?) })
            }
            _ => Err(self.unsupported(f, &format!(
                "unsupported function type in <{}> `{}`; Sinew supports Constant, LinearFunction, SimmSpline, PolynomialFunction and MultiplierFunction",
                owner.tag_name().name(),
                name_of(owner)
            ))),
        }
    }

    fn function_child(&self, owner: Node, tag: &str) -> Result<FunctionSpec, ImportError> {
        let holder = self.required(owner, tag)?;
        let f = children(holder).next().ok_or_else(|| self.missing(holder, "function element"))?;
        self.function(owner, f)
    }

    #[allow(clippy::type_complexity)]
    fn forces(
        &self,
        model: Node,
        bodies: &[BodySpec],
        joints: &[JointSpec],
        wrap_objects: &[WrapObjectSpec],
        notes: &mut Vec<String>,
    ) -> Result<(Vec<MuscleSpec>, Vec<MuscleGroupSpec>, Vec<ActuatorSpec>), ImportError> {
        let Some(set) = child(model, "ForceSet") else { return Ok((Vec::new(), Vec::new(), Vec::new())) };
        let coord_exists = |name: &str| joints.iter().any(|j| j.coordinates.iter().any(|c| c.name == name));
        let mut muscles = Vec::new();
        let mut actuators = Vec::new();
        let mut skipped = Vec::new();
        let mut millard = Vec::new();
        if let Some(objects) = child(set, "objects") {
            for m in children(objects) {
                if m.has_tag_name("CoordinateActuator") {
                    if self.applies_force(m)? {
                        actuators.push(self.coordinate_actuator(m, &coord_exists)?);
                    } else {
                        skipped.push(name_of(m));
                    }
                    continue;
                }
                let curves = match m.tag_name().name() {
                    "Thelen2003Muscle" => CurveFamily::Thelen2003,
                    "DeGrooteFregly2016Muscle" => CurveFamily::DeGroote2016,
                    "Millard2012EquilibriumMuscle" => {
                        millard.push(name_of(m));
                        CurveFamily::Millard2012
                    }
                    _ => return Err(self.unsupported(m, "Sinew imports Thelen2003Muscle, Millard2012EquilibriumMuscle, DeGrooteFregly2016Muscle and CoordinateActuator; other forces and actuators are not supported")),
                };
                if !self.applies_force(m)? {
                    skipped.push(name_of(m));
                    continue;
                }
                muscles.push(self.muscle(m, bodies, &coord_exists, wrap_objects, curves)?);
            }
        }
        if !millard.is_empty() {
            notes.push(format!(
                "{} Millard2012EquilibriumMuscle(s): their active force-length, force-velocity and fiber \
                 force-length curves are OpenSim's (quintic Bezier, from each muscle's curve properties); \
                 the tendon is rigid and fiber damping is left out, as for every muscle in Sinew",
                millard.len()
            ));
        }
        if !skipped.is_empty() {
            notes.push(format!(
                "skipped {} muscle(s) or actuator(s) with appliesForce=false: {}",
                skipped.len(),
                skipped.join(", ")
            ));
        }
        let mut groups = Vec::new();
        if let Some(gs) = child(set, "groups") {
            for g in children(gs) {
                if !g.has_tag_name("ObjectGroup") {
                    continue;
                }
                let members: Vec<String> = child(g, "members")
                    .map(|n| {
                        text_of(n)
                            .split_whitespace()
                            .filter(|m| !skipped.iter().any(|s| s == m))
                            .map(str::to_owned)
                            .collect()
                    })
                    .unwrap_or_default();
                for member in &members {
                    if !muscles.iter().any(|m: &MuscleSpec| &m.name == member) {
                        return Err(ImportError::UnknownReference {
                            path: self.path.clone(),
                            line: self.line(g),
                            element: "ObjectGroup".to_owned(),
                            name: name_of(g),
                            kind: "muscle",
                            target: member.clone(),
                        });
                    }
                }
                groups.push(MuscleGroupSpec { name: name_of(g), muscles: members });
            }
        }
        Ok((muscles, groups, actuators))
    }

    /// Every body's (and ground's) wrap objects: `WrapCylinder`, `WrapSphere`, `WrapEllipsoid`
    /// and `WrapTorus`; any other kind is refused.
    fn wrap_objects(&self, model: Node) -> Result<Vec<WrapObjectSpec>, ImportError> {
        let mut out = Vec::new();
        let mut holders: Vec<(String, Node)> = Vec::new();
        if let Some(ground) = child(model, "Ground") {
            holders.push((GROUND.to_owned(), ground));
        }
        if let Some(objects) = child(model, "BodySet").and_then(|set| child(set, "objects")) {
            for b in children(objects) {
                holders.push((name_of(b), b));
            }
        }
        for (body, holder) in holders {
            let Some(objects) = child(holder, "WrapObjectSet").and_then(|set| child(set, "objects")) else {
                continue;
            };
            for w in children(objects) {
                let shape = match w.tag_name().name() {
                    "WrapCylinder" => {
                        WrapShapeSpec::Cylinder { radius: self.scalar(w, "radius")?, length: self.scalar(w, "length")? }
                    }
                    "WrapSphere" => WrapShapeSpec::Sphere { radius: self.scalar(w, "radius")? },
                    "WrapEllipsoid" => WrapShapeSpec::Ellipsoid { radii: self.fixed::<3>(w, "dimensions")? },
                    // (OpenSim's property defaults: 0.01 and 0.05 m)
                    "WrapTorus" => WrapShapeSpec::Torus {
                        inner_radius: self.scalar_or(w, "inner_radius", 0.01)?,
                        outer_radius: self.scalar_or(w, "outer_radius", 0.05)?,
                    },
                    _ => {
                        return Err(self.unsupported(
                            w,
                            "Sinew wraps over WrapCylinder, WrapSphere, WrapEllipsoid and WrapTorus; other wrap objects are \
                             not supported",
                        ));
                    }
                };
                let quadrant = child(w, "quadrant").map_or_else(|| "all".to_owned(), |q| text_of(q).trim().to_owned());
                if quadrant.parse::<sinew_model::wrap::Quadrant>().is_err() {
                    let field = self.required(w, "quadrant")?;
                    return Err(self.invalid(w, field, text_of(field), "expected all, +x, -x, +y, -y, +z or -z"));
                }
                out.push(WrapObjectSpec {
                    name: name_of(w),
                    body: if self.legacy && body == GROUND { GROUND.to_owned() } else { body.clone() },
                    translation: if child(w, "translation").is_some() {
                        self.fixed::<3>(w, "translation")?
                    } else {
                        [0.0; 3]
                    },
                    orientation: if child(w, "xyz_body_rotation").is_some() {
                        self.fixed::<3>(w, "xyz_body_rotation")?
                    } else {
                        [0.0; 3]
                    },
                    shape,
                    quadrant,
                    active: self.boolean(w, "active", true)?,
                });
            }
        }
        Ok(out)
    }

    /// The constraint set: `CoordinateCouplerConstraint`s with one independent coordinate and
    /// an affine coupling function become [`CouplerSpec`]s; a constraint that is not enforced
    /// is noted and left out; any other constraint is refused.
    fn constraints(
        &self,
        model: Node,
        joints: &[JointSpec],
        notes: &mut Vec<String>,
    ) -> Result<Vec<CouplerSpec>, ImportError> {
        let mut out = Vec::new();
        let Some(objects) = child(model, "ConstraintSet").and_then(|set| child(set, "objects")) else {
            return Ok(out);
        };
        let coord_exists = |name: &str| joints.iter().any(|j| j.coordinates.iter().any(|c| c.name == name));
        for c in children(objects) {
            if !c.has_tag_name("CoordinateCouplerConstraint") {
                return Err(self.unsupported(
                    c,
                    "Sinew supports CoordinateCouplerConstraint only; other kinematic constraints are not supported",
                ));
            }
            // OpenSim 4 says `isEnforced`; 3.x said `isDisabled`.
            let enforced = self.boolean(c, "isEnforced", true)? && !self.boolean(c, "isDisabled", false)?;
            if !enforced {
                notes.push(format!("constraint `{}` (line {}) is not enforced: left out", name_of(c), self.line(c)));
                continue;
            }
            let names_field = self.required(c, "independent_coordinate_names")?;
            let names: Vec<&str> = text_of(names_field).split_whitespace().collect();
            let [independent] = names.as_slice() else {
                return Err(self.invalid(
                    c,
                    names_field,
                    text_of(names_field),
                    "Sinew supports a coupler with exactly one independent coordinate",
                ));
            };
            let dependent_field = self.required(c, "dependent_coordinate_name")?;
            let dependent = text_of(dependent_field);
            for (field, name) in [(names_field, *independent), (dependent_field, dependent)] {
                if !coord_exists(name) {
                    return Err(ImportError::UnknownReference {
                        path: self.path.clone(),
                        line: self.line(field),
                        element: "CoordinateCouplerConstraint".to_owned(),
                        name: name_of(c),
                        kind: "coordinate",
                        target: name.to_owned(),
                    });
                }
            }
            let function = self.function_child(c, "coupled_coordinates_function")?;
            let scale = self.scalar_or(c, "scale_factor", 1.0)?;
            let Some((slope, intercept)) = function.as_affine() else {
                let field = self.required(c, "coupled_coordinates_function")?;
                return Err(self.unsupported(
                    children(field).next().unwrap_or(field),
                    &format!(
                        "constraint `{}`: a non-linear coupling function is not supported (Sinew eliminates a coupled coordinate exactly for an affine one: LinearFunction, Constant, a first-order PolynomialFunction)",
                        name_of(c)
                    ),
                ));
            };
            out.push(CouplerSpec {
                name: name_of(c),
                dependent: dependent.to_owned(),
                independent: (*independent).to_owned(),
                slope: scale * slope,
                intercept: scale * intercept,
            });
        }
        if !out.is_empty() {
            notes.push(format!(
                "{} coordinate coupler(s): {} follow(s) {} (no degree of freedom of its own; the per-frame problem supplies its generalized force as the constraint's)",
                out.len(),
                out.iter().map(|c| c.dependent.as_str()).collect::<Vec<_>>().join(", "),
                out.iter().map(|c| c.independent.as_str()).collect::<Vec<_>>().join(", "),
            ));
        }
        Ok(out)
    }

    /// A `CoordinateActuator`: its coordinate, optimal force and control bounds (OpenSim's
    /// defaults: optimal force 1, controls unbounded).
    fn coordinate_actuator(&self, a: Node, exists: &dyn Fn(&str) -> bool) -> Result<ActuatorSpec, ImportError> {
        let coordinate = self.coordinate_ref(a, "coordinate", exists)?;
        let optimal_force = self.scalar_or(a, "optimal_force", 1.0)?;
        if optimal_force <= 0.0 {
            let field = child(a, "optimal_force").unwrap_or(a);
            return Err(self.invalid(a, field, text_of(field), "optimal_force must be > 0"));
        }
        let min_control = self.bound_or(a, "min_control", f64::NEG_INFINITY)?;
        let max_control = self.bound_or(a, "max_control", f64::INFINITY)?;
        if min_control > max_control {
            let field = child(a, "min_control").unwrap_or(a);
            return Err(self.invalid(a, field, text_of(field), "min_control is above max_control"));
        }
        Ok(ActuatorSpec { name: name_of(a), coordinate, optimal_force, min_control, max_control })
    }

    fn coordinate_ref(&self, owner: Node, socket: &str, exists: &dyn Fn(&str) -> bool) -> Result<String, ImportError> {
        let field = self.required(owner, self.socket(socket))?;
        let last = last_component(text_of(field));
        if exists(last) {
            Ok(last.to_owned())
        } else {
            Err(ImportError::UnknownReference {
                path: self.path.clone(),
                line: self.line(field),
                element: owner.tag_name().name().to_owned(),
                name: name_of(owner),
                kind: "coordinate",
                target: text_of(field).to_owned(),
            })
        }
    }

    fn muscle(
        &self,
        m: Node,
        bodies: &[BodySpec],
        coord_exists: &dyn Fn(&str) -> bool,
        wrap_objects: &[WrapObjectSpec],
        curves: CurveFamily,
    ) -> Result<MuscleSpec, ImportError> {
        let path_node = self.required(m, "GeometryPath")?;
        let mut wraps = Vec::new();
        if let Some(objects) = child(path_node, "PathWrapSet").and_then(|set| child(set, "objects")) {
            for w in children(objects) {
                if !w.has_tag_name("PathWrap") {
                    return Err(self.unsupported(w, "a PathWrapSet holds PathWrap elements"));
                }
                let object_field = self.required(w, "wrap_object")?;
                let range = if child(w, "range").is_some() {
                    let field = self.required(w, "range")?;
                    let r = self.fixed::<2>(w, "range")?;
                    if r[0] < 0.0 || r[1] < 0.0 {
                        None
                    } else if r[0] < 1.0 || r[1] < r[0] || r.iter().any(|v| v.fract() != 0.0) {
                        return Err(self.invalid(
                            w,
                            field,
                            text_of(field),
                            "expected two 1-based point numbers, first <= last, or -1 -1",
                        ));
                    } else {
                        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                        Some([r[0] as usize, r[1] as usize])
                    }
                } else {
                    None
                };
                let object = last_component(text_of(object_field).trim());
                if !wrap_objects.iter().any(|o| o.name == object) {
                    return Err(ImportError::UnknownReference {
                        path: self.path.clone(),
                        line: self.line(object_field),
                        element: "PathWrap".to_owned(),
                        name: name_of(m),
                        kind: "wrap object",
                        target: object.to_owned(),
                    });
                }
                let method = child(w, "method").map_or_else(|| "hybrid".to_owned(), |n| text_of(n).trim().to_owned());
                if method.parse::<sinew_model::wrap::EllipsoidMethod>().is_err() {
                    let field = self.required(w, "method")?;
                    return Err(self.invalid(w, field, text_of(field), "expected hybrid, midpoint or axial"));
                }
                wraps.push(PathWrapSpec { object: object.to_owned(), range, method });
            }
        }
        let pps = self.required(path_node, "PathPointSet")?;
        let objects = self.required(pps, "objects")?;
        let mut path = Vec::new();
        for p in children(objects) {
            let body = self.body_ref(p, "socket_parent_frame", bodies)?;
            let kind = match p.tag_name().name() {
                "PathPoint" => PathPointKind::Fixed { location: self.fixed::<3>(p, "location")? },
                "ConditionalPathPoint" => PathPointKind::Conditional {
                    location: self.fixed::<3>(p, "location")?,
                    coordinate: self.coordinate_ref(p, "socket_coordinate", coord_exists)?,
                    range: self.fixed::<2>(p, "range")?,
                },
                "MovingPathPoint" => {
                    let comp = |axis: &str| -> Result<MovingComponent, ImportError> {
                        Ok(MovingComponent {
                            coordinate: self.coordinate_ref(p, &format!("socket_{axis}_coordinate"), coord_exists)?,
                            function: self.function_child(p, &format!("{axis}_location"))?,
                        })
                    };
                    PathPointKind::Moving { location: [comp("x")?, comp("y")?, comp("z")?] }
                }
                _ => {
                    return Err(
                        self.unsupported(p, "path points must be PathPoint, ConditionalPathPoint or MovingPathPoint")
                    );
                }
            };
            path.push(PathPointSpec { name: name_of(p), body, kind });
        }
        let defaults = ThelenParams::default();
        Ok(MuscleSpec {
            name: name_of(m),
            max_isometric_force: self.scalar(m, "max_isometric_force")?,
            optimal_fiber_length: self.scalar(m, "optimal_fiber_length")?,
            tendon_slack_length: self.scalar(m, "tendon_slack_length")?,
            pennation_angle_at_optimal: self.scalar_or(m, "pennation_angle_at_optimal", 0.0)?,
            max_contraction_velocity: self.scalar_or(m, "max_contraction_velocity", 10.0)?,
            thelen: ThelenParams {
                fmax_tendon_strain: self.scalar_or(m, "FmaxTendonStrain", defaults.fmax_tendon_strain)?,
                fmax_muscle_strain: self.scalar_or(m, "FmaxMuscleStrain", defaults.fmax_muscle_strain)?,
                kshape_active: self.scalar_or(m, "KshapeActive", defaults.kshape_active)?,
                kshape_passive: self.scalar_or(m, "KshapePassive", defaults.kshape_passive)?,
                af: self.scalar_or(m, "Af", defaults.af)?,
                flen: self.scalar_or(m, "Flen", defaults.flen)?,
            },
            activation_time_constant: self.scalar_or(m, "activation_time_constant", 0.01)?,
            deactivation_time_constant: self.scalar_or(m, "deactivation_time_constant", 0.04)?,
            millard: (curves == CurveFamily::Millard2012).then(|| self.millard_params(m)).transpose()?,
            curves,
            path,
            wraps,
        })
    }
}

impl Cx<'_, '_> {
    /// A Millard muscle's curve properties (OpenSim's defaults where a curve or a property is
    /// absent; the fiber force-length curve's optional properties stay unset unless given).
    fn millard_params(&self, m: Node) -> Result<sinew_model::spec::MillardCurveParams, ImportError> {
        use sinew_model::millard::{ActiveForceLengthParams, FiberForceLengthParams, ForceVelocityParams};
        let mut p = sinew_model::spec::MillardCurveParams::default();
        if let Some(c) = child(m, "ActiveForceLengthCurve") {
            let d = ActiveForceLengthParams::default();
            p.active = ActiveForceLengthParams {
                min_norm_active_fiber_length: self.scalar_or(
                    c,
                    "min_norm_active_fiber_length",
                    d.min_norm_active_fiber_length,
                )?,
                transition_norm_fiber_length: self.scalar_or(
                    c,
                    "transition_norm_fiber_length",
                    d.transition_norm_fiber_length,
                )?,
                max_norm_active_fiber_length: self.scalar_or(
                    c,
                    "max_norm_active_fiber_length",
                    d.max_norm_active_fiber_length,
                )?,
                shallow_ascending_slope: self.scalar_or(c, "shallow_ascending_slope", d.shallow_ascending_slope)?,
                minimum_value: self.scalar_or(c, "minimum_value", d.minimum_value)?,
            };
        }
        if let Some(c) = child(m, "ForceVelocityCurve") {
            let d = ForceVelocityParams::default();
            p.velocity = ForceVelocityParams {
                concentric_slope_at_vmax: self.scalar_or(c, "concentric_slope_at_vmax", d.concentric_slope_at_vmax)?,
                concentric_slope_near_vmax: self.scalar_or(
                    c,
                    "concentric_slope_near_vmax",
                    d.concentric_slope_near_vmax,
                )?,
                isometric_slope: self.scalar_or(c, "isometric_slope", d.isometric_slope)?,
                eccentric_slope_at_vmax: self.scalar_or(c, "eccentric_slope_at_vmax", d.eccentric_slope_at_vmax)?,
                eccentric_slope_near_vmax: self.scalar_or(
                    c,
                    "eccentric_slope_near_vmax",
                    d.eccentric_slope_near_vmax,
                )?,
                max_eccentric_velocity_force_multiplier: self.scalar_or(
                    c,
                    "max_eccentric_velocity_force_multiplier",
                    d.max_eccentric_velocity_force_multiplier,
                )?,
                concentric_curviness: self.scalar_or(c, "concentric_curviness", d.concentric_curviness)?,
                eccentric_curviness: self.scalar_or(c, "eccentric_curviness", d.eccentric_curviness)?,
            };
        }
        if let Some(c) = child(m, "FiberForceLengthCurve") {
            let d = FiberForceLengthParams::default();
            let optional = |tag: &str| -> Result<Option<f64>, ImportError> {
                if child(c, tag).is_some() { self.scalar(c, tag).map(Some) } else { Ok(None) }
            };
            p.passive = FiberForceLengthParams {
                strain_at_zero_force: self.scalar_or(c, "strain_at_zero_force", d.strain_at_zero_force)?,
                strain_at_one_norm_force: self.scalar_or(c, "strain_at_one_norm_force", d.strain_at_one_norm_force)?,
                stiffness_at_low_force: optional("stiffness_at_low_force")?,
                stiffness_at_one_norm_force: optional("stiffness_at_one_norm_force")?,
                curviness: optional("curviness")?,
            };
        }
        Ok(p)
    }
}

/// The kinds of wrap objects, counted (`2 cylinder(s), 1 sphere(s)`).
fn wrap_kinds(objects: &[WrapObjectSpec]) -> String {
    let count = |f: fn(&WrapShapeSpec) -> bool| objects.iter().filter(|o| f(&o.shape)).count();
    let kinds = [
        (count(|s| matches!(s, WrapShapeSpec::Cylinder { .. })), "cylinder(s)"),
        (count(|s| matches!(s, WrapShapeSpec::Sphere { .. })), "sphere(s)"),
        (count(|s| matches!(s, WrapShapeSpec::Ellipsoid { .. })), "ellipsoid(s)"),
        (count(|s| matches!(s, WrapShapeSpec::Torus { .. })), "torus(es)"),
    ];
    kinds.iter().filter(|(n, _)| *n > 0).map(|(n, k)| format!("{n} {k}")).collect::<Vec<_>>().join(", ")
}

/// OpenSim's `Coordinate` range when the file gives none (its property default).
const OPENSIM_DEFAULT_RANGE: [f64; 2] = [-10.0, 10.0];

/// What an unsupported joint's error says.
const SUPPORTED_JOINTS: &str = "Sinew reads CustomJoint, PinJoint, SliderJoint, UniversalJoint, GimbalJoint, BallJoint, \
     FreeJoint and WeldJoint; express the joint as a CustomJoint";

/// The axes of a fixed-layout joint's custom-joint form, rotations then translations: x, y, z
/// (a pin turns about z, the first axis of its layout below).
const LAYOUT_AXES: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Which coordinate drives each of the six axes (rotations about x, y, z in turn in the
/// rotating frame, then translations along the parent frame's x, y, z) of one of OpenSim's
/// fixed-layout joints (Simbody's mobilizers): a pin turns about the joint frames' common z, a
/// slider moves along their x, a universal joint turns about x then the new y, gimbal, ball and
/// free joints about x, y, z in turn (body-fixed: OpenSim's coordinates of a ball joint), a
/// free joint then moves along the parent's x, y, z, and a weld does not move.
struct JointLayout {
    driven: [Option<usize>; 6],
}

impl JointLayout {
    fn of(kind: &str) -> Option<Self> {
        let driven = match kind {
            "WeldJoint" => [None; 6],
            // A rotation about z alone: the x and y rotations are constant zero.
            "PinJoint" => [None, None, Some(0), None, None, None],
            "SliderJoint" => [None, None, None, Some(0), None, None],
            "UniversalJoint" => [Some(0), Some(1), None, None, None, None],
            "GimbalJoint" | "BallJoint" => [Some(0), Some(1), Some(2), None, None, None],
            "FreeJoint" => [Some(0), Some(1), Some(2), Some(3), Some(4), Some(5)],
            _ => return None,
        };
        Some(Self { driven })
    }
}
