//! glTF binary (`.glb`) export: the model's bodies as a node hierarchy with a box mesh per
//! body, and a motion as animation channels (translation and rotation of every body node
//! relative to its parent body), for Blender, game engines and glTF viewers.
//!
//! Node transforms are the bodies' poses relative to their parent bodies from Sinew's forward
//! kinematics, so a viewer composing the hierarchy reproduces the model exactly (up to f32).
//! Units: metres, seconds; axes as Sinew's ground (Y up), which is also glTF's convention.

use std::collections::BTreeMap;

use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use nalgebra::{IsometryMatrix3, UnitQuaternion, Vector3};
use sinew_model::{Model, forward_kinematics};

/// A mesh for each body: an elongated box from the body's origin toward its children's joints
/// (or through its centre of mass for a leaf), as `(positions, normals, indices)` in the body
/// frame.
fn body_box(model: &Model, kin: &sinew_model::Data, b: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u16>) {
    // Segment direction in the body frame.
    let inv = kin.world_from_body[b].inverse();
    let children: Vec<Vector3<f64>> = model
        .joints()
        .iter()
        .filter(|j| j.parent.index() == b)
        .map(|j| (inv * nalgebra::Point3::from(kin.world_from_body[j.child.index()].translation.vector)).coords)
        .collect();
    let end = if children.is_empty() {
        model.bodies()[b].mass_center * 2.0
    } else {
        #[allow(clippy::cast_precision_loss)]
        let n = children.len() as f64;
        children.iter().sum::<Vector3<f64>>() / n
    };
    let len = end.norm().max(0.04);
    let axis = if end.norm() > 1e-6 { end / end.norm() } else { Vector3::new(0.0, -1.0, 0.0) };
    let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = axis.cross(&helper).normalize();
    let w = axis.cross(&u);
    let half = (0.12 * len).max(0.02);
    // 8 corners; 6 faces × 4 vertices with flat normals.
    let corner = |a: f64, s: f64, t: f64| end * a + u * s * half + w * t * half;
    type Face = ([f64; 3], [(f64, f64, f64); 4]);
    let faces: [Face; 6] = [
        ([0.0, 1.0, 0.0], [(0.0, 1.0, -1.0), (1.0, 1.0, -1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 1.0)]),
        ([0.0, -1.0, 0.0], [(0.0, -1.0, 1.0), (1.0, -1.0, 1.0), (1.0, -1.0, -1.0), (0.0, -1.0, -1.0)]),
        ([0.0, 0.0, 1.0], [(0.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, -1.0, 1.0), (0.0, -1.0, 1.0)]),
        ([0.0, 0.0, -1.0], [(0.0, -1.0, -1.0), (1.0, -1.0, -1.0), (1.0, 1.0, -1.0), (0.0, 1.0, -1.0)]),
        ([1.0, 0.0, 0.0], [(1.0, -1.0, -1.0), (1.0, -1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 1.0, -1.0)]),
        ([-1.0, 0.0, 0.0], [(0.0, 1.0, -1.0), (0.0, 1.0, 1.0), (0.0, -1.0, 1.0), (0.0, -1.0, -1.0)]),
    ];
    let (mut p, mut nrm, mut idx) = (Vec::new(), Vec::new(), Vec::new());
    for (normal_local, quad) in faces {
        // Normal in the body frame: along the segment (x), u (y) or w (z) of the box basis.
        let nl = axis * normal_local[0] + u * normal_local[1] + w * normal_local[2];
        #[allow(clippy::cast_possible_truncation)]
        let base = p.len() as u16;
        for (a, s, t) in quad {
            let c = corner(a, s, t);
            #[allow(clippy::cast_possible_truncation)]
            p.push([c.x as f32, c.y as f32, c.z as f32]);
            #[allow(clippy::cast_possible_truncation)]
            nrm.push([nl.x as f32, nl.y as f32, nl.z as f32]);
        }
        idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    (p, nrm, idx)
}

/// Buffer under construction: bytes plus views/accessors pushed into the root.
struct Bin {
    data: Vec<u8>,
}

/// How an accessor reads its view.
struct Layout {
    component: json::accessor::ComponentType,
    type_: json::accessor::Type,
    count: usize,
    target: Option<json::buffer::Target>,
    min: Option<json::Value>,
    max: Option<json::Value>,
}

impl Bin {
    fn align(&mut self) {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
    }

    /// Appends `bytes` as a new buffer view (4-byte aligned) with one accessor over it.
    fn push_accessor(&mut self, root: &mut json::Root, bytes: &[u8], layout: Layout) -> json::Index<json::Accessor> {
        self.align();
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        let view = root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: layout.target.map(Valid),
            extensions: None,
            extras: Default::default(),
        });
        root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: Some(USize64(0)),
            count: USize64::from(layout.count),
            component_type: Valid(json::accessor::GenericComponentType(layout.component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(layout.type_),
            min: layout.min,
            max: layout.max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn push_f32(
        &mut self,
        root: &mut json::Root,
        values: &[f32],
        components: usize,
        with_bounds: bool,
        vertex: bool,
    ) -> json::Index<json::Accessor> {
        let (min, max) = if with_bounds {
            let mut lo = vec![f32::INFINITY; components];
            let mut hi = vec![f32::NEG_INFINITY; components];
            for (k, v) in values.iter().enumerate() {
                lo[k % components] = lo[k % components].min(*v);
                hi[k % components] = hi[k % components].max(*v);
            }
            (Some(json::Value::from(lo)), Some(json::Value::from(hi)))
        } else {
            (None, None)
        };
        let type_ = match components {
            1 => json::accessor::Type::Scalar,
            3 => json::accessor::Type::Vec3,
            _ => json::accessor::Type::Vec4,
        };
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let layout = Layout {
            component: json::accessor::ComponentType::F32,
            type_,
            count: values.len() / components,
            target: vertex.then_some(json::buffer::Target::ArrayBuffer),
            min,
            max,
        };
        self.push_accessor(root, &bytes, layout)
    }

    fn push_u16(&mut self, root: &mut json::Root, values: &[u16]) -> json::Index<json::Accessor> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let layout = Layout {
            component: json::accessor::ComponentType::U16,
            type_: json::accessor::Type::Scalar,
            count: values.len(),
            target: Some(json::buffer::Target::ElementArrayBuffer),
            min: None,
            max: None,
        };
        self.push_accessor(root, &bytes, layout)
    }
}

/// Writes a `.glb` of `model` moving through the poses `q[k]` at `time[k]` (model order, SI;
/// `time` strictly increasing). Returns the file's bytes.
///
/// # Panics
/// If `time` and `q` differ in length or are empty, or a pose has the wrong length
/// (programming errors; motions are validated where they are read).
#[must_use]
pub fn glb_bytes(model: &Model, name: &str, time: &[f64], q: &[Vec<f64>]) -> Vec<u8> {
    assert!(!time.is_empty() && time.len() == q.len(), "glb_bytes: one pose per time");
    let mut root = json::Root::default();
    root.asset.generator = Some(format!("Sinew {}", env!("CARGO_PKG_VERSION")));
    let mut bin = Bin { data: Vec::new() };
    let mut kin = sinew_model::Data::new(model);
    forward_kinematics(model, &mut kin, &q[0]);
    let node_of_body = push_body_nodes(model, &kin, &mut root, &mut bin);
    push_scene(model, &node_of_body, name, &mut root);
    if time.len() > 1 {
        push_animation(model, &mut kin, &node_of_body, name, time, q, &mut root, &mut bin);
    }
    bin.align();
    root.push(json::Buffer {
        byte_length: USize64::from(bin.data.len()),
        extensions: None,
        extras: Default::default(),
        name: None,
        uri: None,
    });
    glb_container(&root, &bin)
}

/// Pose of body `b` relative to its parent body, after [`forward_kinematics`].
fn local_pose(model: &Model, kin: &sinew_model::Data, b: usize) -> IsometryMatrix3<f64> {
    let parent = model.bodies()[b].parent.index();
    kin.world_from_body[parent].inverse() * kin.world_from_body[b]
}

/// Meshes and nodes, one per body (ground excluded), parents first, posed as in `kin`; returns
/// each body's node (`None` for ground).
fn push_body_nodes(
    model: &Model,
    kin: &sinew_model::Data,
    root: &mut json::Root,
    bin: &mut Bin,
) -> Vec<Option<json::Index<json::Node>>> {
    let nb = model.nbodies();
    let mut node_of_body = vec![None; nb];
    for b in 1..nb {
        let (p, n, idx) = body_box(model, kin, b);
        let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let pos = bin.push_f32(root, &flat(&p), 3, true, true);
        let nor = bin.push_f32(root, &flat(&n), 3, false, true);
        let ind = bin.push_u16(root, &idx);
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), pos);
        attributes.insert(Valid(json::mesh::Semantic::Normals), nor);
        let mesh = root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some(model.bodies()[b].name.clone()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: Some(ind),
                material: None,
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        let t = local_pose(model, kin, b);
        let r = UnitQuaternion::from_rotation_matrix(&t.rotation);
        #[allow(clippy::cast_possible_truncation)]
        let node = root.push(json::Node {
            camera: None,
            children: None,
            extensions: None,
            extras: Default::default(),
            matrix: None,
            mesh: Some(mesh),
            name: Some(model.bodies()[b].name.clone()),
            rotation: Some(json::scene::UnitQuaternion([r.i as f32, r.j as f32, r.k as f32, r.w as f32])),
            scale: None,
            translation: Some([t.translation.x as f32, t.translation.y as f32, t.translation.z as f32]),
            skin: None,
            weights: None,
        });
        node_of_body[b] = Some(node);
        let parent = model.bodies()[b].parent.index();
        if let Some(pn) = node_of_body[parent] {
            let pnode = &mut root.nodes[pn.value()];
            pnode.children.get_or_insert_with(Vec::new).push(node);
        }
    }
    node_of_body
}

/// The scene `name`, holding the nodes of the bodies on ground.
fn push_scene(model: &Model, node_of_body: &[Option<json::Index<json::Node>>], name: &str, root: &mut json::Root) {
    let top: Vec<_> = (1..model.nbodies())
        .filter(|&b| model.bodies()[b].parent.index() == 0)
        .filter_map(|b| node_of_body[b])
        .collect();
    let scene = root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some(name.to_owned()),
        nodes: top,
    });
    root.scene = Some(scene);
}

/// The animation `name`: per body node, translation and rotation keys at every time (the poses
/// of `q`, through forward kinematics on `kin`).
#[allow(clippy::too_many_arguments)]
fn push_animation(
    model: &Model,
    kin: &mut sinew_model::Data,
    node_of_body: &[Option<json::Index<json::Node>>],
    name: &str,
    time: &[f64],
    q: &[Vec<f64>],
    root: &mut json::Root,
    bin: &mut Bin,
) {
    let nb = model.nbodies();
    #[allow(clippy::cast_possible_truncation)]
    let times: Vec<f32> = time.iter().map(|t| (t - time[0]) as f32).collect();
    let input = bin.push_f32(root, &times, 1, true, false);
    let mut trans: Vec<Vec<f32>> = vec![Vec::with_capacity(3 * time.len()); nb];
    let mut rots: Vec<Vec<f32>> = vec![Vec::with_capacity(4 * time.len()); nb];
    for pose in q {
        forward_kinematics(model, kin, pose);
        for b in 1..nb {
            let t = local_pose(model, kin, b);
            let r = UnitQuaternion::from_rotation_matrix(&t.rotation);
            #[allow(clippy::cast_possible_truncation)]
            trans[b].extend([t.translation.x as f32, t.translation.y as f32, t.translation.z as f32]);
            #[allow(clippy::cast_possible_truncation)]
            rots[b].extend([r.i as f32, r.j as f32, r.k as f32, r.w as f32]);
        }
    }
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    for b in 1..nb {
        let node = node_of_body[b].expect("every body has a node");
        for (values, comps, path) in
            [(&trans[b], 3, json::animation::Property::Translation), (&rots[b], 4, json::animation::Property::Rotation)]
        {
            let output = bin.push_f32(root, values, comps, false, false);
            samplers.push(json::animation::Sampler {
                extensions: None,
                extras: Default::default(),
                input,
                interpolation: Valid(json::animation::Interpolation::Linear),
                output,
            });
            channels.push(json::animation::Channel {
                sampler: json::Index::new(u32::try_from(samplers.len() - 1).expect("few samplers")),
                target: json::animation::Target {
                    extensions: None,
                    extras: Default::default(),
                    node,
                    path: Valid(path),
                },
                extensions: None,
                extras: Default::default(),
            });
        }
    }
    root.push(json::Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some(name.to_owned()),
        samplers,
    });
}

/// The GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded, `bin` is
/// already aligned).
fn glb_container(root: &json::Root, bin: &Bin) -> Vec<u8> {
    let mut json_bytes = json::serialize::to_vec(root).expect("glTF JSON serializes");
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.data.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&u32::try_from(total).expect("glb under 4 GiB").to_le_bytes());
    out.extend_from_slice(&u32::try_from(json_bytes.len()).expect("small").to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&u32::try_from(bin.data.len()).expect("small").to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin.data);
    out
}
