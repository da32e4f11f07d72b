//! GPU side of the 3D view: pipelines, buffers and an offscreen colour + depth target, created
//! once and reused (the vertex buffer grows when a frame needs more room, the target follows
//! the viewport's size).
//!
//! The scene is drawn into the offscreen target (it has its own depth buffer, which egui's
//! render pass lacks), then the paint callback copies it into egui's pass with a full-screen
//! triangle. `--screenshot` uses the same [`SceneGpu::render`] and reads the target back.

use egui_wgpu::wgpu;
use wgpu::util::DeviceExt;

use crate::camera::OrbitCamera;
use crate::scene::{SceneBuffers, Vertex};

/// Colour format of the offscreen target (values are gamma-space colours, stored as is).
pub const TARGET_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Background colour of the 3D view.
pub const BACKGROUND: [f64; 4] = [0.13, 0.14, 0.16, 1.0];

const SCENE_SHADER: &str = r"
struct Uniforms { view_proj: mat4x4<f32>, light: vec4<f32> };
@group(0) @binding(0) var<uniform> u: Uniforms;
struct VsIn { @location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>, @location(2) color: vec4<f32> };
struct VsOut { @builtin(position) clip: vec4<f32>, @location(0) normal: vec3<f32>, @location(1) color: vec4<f32> };
@vertex fn vs(v: VsIn) -> VsOut {
  var o: VsOut;
  o.clip = u.view_proj * vec4<f32>(v.pos, 1.0);
  o.normal = v.normal;
  o.color = v.color;
  return o;
}
@fragment fn fs(i: VsOut) -> @location(0) vec4<f32> {
  if (dot(i.normal, i.normal) < 1e-6) { return i.color; }
  let n = normalize(i.normal);
  let l = normalize(u.light.xyz);
  let shade = 0.38 + 0.62 * max(dot(n, l), 0.0) + 0.12 * max(dot(n, -l), 0.0);
  return vec4<f32>(i.color.rgb * shade, i.color.a);
}
";

const BLIT_SHADER: &str = r"
@group(0) @binding(0) var t: texture_2d<f32>;
@group(0) @binding(1) var s: sampler;
struct O { @builtin(position) p: vec4<f32>, @location(0) uv: vec2<f32> };
@vertex fn vs(@builtin(vertex_index) i: u32) -> O {
  var o: O;
  let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
  o.p = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
  o.uv = uv;
  return o;
}
@fragment fn fs(o: O) -> @location(0) vec4<f32> { return textureSample(t, s, o.uv); }
@fragment fn fs_srgb(o: O) -> @location(0) vec4<f32> {
  let c = textureSample(t, s, o.uv);
  return vec4<f32>(pow(c.rgb, vec3<f32>(2.2)), c.a);
}
";

/// Uniforms of the scene pass.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Uniforms {
    /// Column-major view-projection matrix.
    pub view_proj: [[f32; 4]; 4],
    /// Direction toward the light (xyz), w unused.
    pub light: [f32; 4],
}

/// The uniforms for a camera looking at `target` \[m\] with the viewport's `aspect` ratio, the
/// world turned by `tilt` \[rad\] so that gravity points down ([`OrbitCamera::view_proj_tilted`]).
#[must_use]
pub fn uniforms(camera: &OrbitCamera, target: glam::Vec3, aspect: f32, tilt: f32) -> Uniforms {
    Uniforms {
        view_proj: camera.view_proj_tilted(target, aspect, tilt).to_cols_array_2d(),
        light: [0.35, 0.9, 0.45, 0.0],
    }
}

struct Target {
    size: [u32; 2],
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    blit_bind_group: Option<wgpu::BindGroup>,
}

/// Pipelines, buffers and the offscreen target of the 3D view.
pub struct SceneGpu {
    opaque: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    blit: Option<wgpu::RenderPipeline>,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    capacity: usize,
    counts: [u32; 3],
    target: Option<Target>,
}

impl SceneGpu {
    /// Creates the pipelines; `output_format` is the format the paint callback blits into
    /// (`None`: offscreen only, as for `--screenshot`).
    #[must_use]
    pub fn new(device: &wgpu::Device, output_format: Option<wgpu::TextureFormat>) -> Self {
        let bgl = Self::uniform_layout(device);
        let [opaque, translucent, lines] = Self::scene_pipelines(device, &bgl);
        let blit_layout = Self::blit_layout(device);
        let blit = output_format.map(|format| Self::blit_pipeline(device, &blit_layout, format));
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("sinew blit"),
            mag_filter: wgpu::FilterMode::Nearest,
            min_filter: wgpu::FilterMode::Nearest,
            ..Default::default()
        });
        let uniforms = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sinew uniforms"),
            contents: bytemuck::bytes_of(&Uniforms { view_proj: [[0.0; 4]; 4], light: [0.0; 4] }),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sinew uniforms"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() }],
        });
        let capacity = 1 << 16;
        let vertices = Self::vertex_buffer(device, capacity);
        Self {
            opaque,
            translucent,
            lines,
            blit,
            blit_layout,
            sampler,
            uniforms,
            bind_group,
            vertices,
            capacity,
            counts: [0; 3],
            target: None,
        }
    }

    /// The scene pass's bind group layout: the uniforms at binding 0.
    fn uniform_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("sinew scene uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        })
    }

    /// The scene's pipelines into the offscreen target: opaque triangles, translucent (ghost)
    /// triangles without depth writes, lines.
    fn scene_pipelines(device: &wgpu::Device, bgl: &wgpu::BindGroupLayout) -> [wgpu::RenderPipeline; 3] {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sinew scene"),
            source: wgpu::ShaderSource::Wgsl(SCENE_SHADER.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sinew scene"),
            bind_group_layouts: &[Some(bgl)],
            immediate_size: 0,
        });
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as wgpu::BufferAddress,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        let pipeline = |label: &str, topology: wgpu::PrimitiveTopology, blend: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs"),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers: &[Some(vertex_layout.clone())],
                },
                primitive: wgpu::PrimitiveState { topology, cull_mode: None, ..Default::default() },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(!blend),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs"),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: TARGET_FORMAT,
                        blend: blend.then_some(wgpu::BlendState::ALPHA_BLENDING),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        [
            pipeline("sinew opaque", wgpu::PrimitiveTopology::TriangleList, false),
            pipeline("sinew ghost", wgpu::PrimitiveTopology::TriangleList, true),
            pipeline("sinew lines", wgpu::PrimitiveTopology::LineList, false),
        ]
    }

    /// The blit's bind group layout: the offscreen colour (binding 0) and its sampler (1).
    fn blit_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("sinew blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        })
    }

    /// The full-screen blit into egui's pass (`format`: egui's target; sRGB targets get the
    /// gamma-space colours linearised).
    fn blit_pipeline(
        device: &wgpu::Device,
        blit_layout: &wgpu::BindGroupLayout,
        format: wgpu::TextureFormat,
    ) -> wgpu::RenderPipeline {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sinew blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT_SHADER.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sinew blit"),
            bind_group_layouts: &[Some(blit_layout)],
            immediate_size: 0,
        });
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("sinew blit"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(if format.is_srgb() { "fs_srgb" } else { "fs" }),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &[Some(wgpu::ColorTargetState { format, blend: None, write_mask: wgpu::ColorWrites::ALL })],
            }),
            multiview_mask: None,
            cache: None,
        })
    }

    fn vertex_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sinew vertices"),
            size: (capacity * std::mem::size_of::<Vertex>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Makes the offscreen target `size` pixels (recreated only when the size changes).
    pub fn ensure_target(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        let size = [size[0].max(1), size[1].max(1)];
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
        let color = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("sinew view colour"),
            size: extent,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: TARGET_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let depth = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("sinew view depth"),
            size: extent,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let color_view = color.create_view(&wgpu::TextureViewDescriptor::default());
        let depth_view = depth.create_view(&wgpu::TextureViewDescriptor::default());
        let blit_bind_group = self.blit.is_some().then(|| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("sinew blit"),
                layout: &self.blit_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&color_view) },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&self.sampler) },
                ],
            })
        });
        self.target = Some(Target { size, color, color_view, depth_view, blit_bind_group });
    }

    /// Uploads a frame's vertices and uniforms (grows the vertex buffer when needed).
    pub fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, scene: &SceneBuffers, uniforms: &Uniforms) {
        let n = scene.len();
        if n > self.capacity {
            self.capacity = n.next_power_of_two();
            self.vertices = Self::vertex_buffer(device, self.capacity);
        }
        let stride = std::mem::size_of::<Vertex>() as u64;
        let mut offset = 0u64;
        for list in [&scene.opaque, &scene.translucent, &scene.lines] {
            if !list.is_empty() {
                queue.write_buffer(&self.vertices, offset * stride, bytemuck::cast_slice(list));
            }
            offset += list.len() as u64;
        }
        self.counts = [scene.opaque.len() as u32, scene.translucent.len() as u32, scene.lines.len() as u32];
        queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(uniforms));
    }

    /// Draws the uploaded frame into the offscreen target (call [`SceneGpu::ensure_target`] first).
    ///
    /// # Panics
    /// Without a target.
    pub fn render(&self, encoder: &mut wgpu::CommandEncoder) {
        let target = self.target.as_ref().expect("ensure_target before render");
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("sinew scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: BACKGROUND[0],
                        g: BACKGROUND[1],
                        b: BACKGROUND[2],
                        a: BACKGROUND[3],
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth_view,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, self.vertices.slice(..));
        let [no, nt, nl] = self.counts;
        if no > 0 {
            pass.set_pipeline(&self.opaque);
            pass.draw(0..no, 0..1);
        }
        if nl > 0 {
            pass.set_pipeline(&self.lines);
            pass.draw(no + nt..no + nt + nl, 0..1);
        }
        if nt > 0 {
            pass.set_pipeline(&self.translucent);
            pass.draw(no..no + nt, 0..1);
        }
    }

    /// Copies the offscreen target into egui's pass (the callback's viewport).
    pub fn blit(&self, pass: &mut wgpu::RenderPass<'static>) {
        let (Some(pipeline), Some(Some(bg))) = (&self.blit, self.target.as_ref().map(|t| t.blit_bind_group.as_ref()))
        else {
            return;
        };
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bg, &[]);
        pass.draw(0..3, 0..1);
    }

    /// Reads the offscreen target back as RGBA8 rows (blocking; for `--screenshot` and tests).
    ///
    /// # Errors
    /// A failed buffer mapping.
    pub fn read_target(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> anyhow::Result<image::RgbaImage> {
        let target = self.target.as_ref().ok_or_else(|| anyhow::anyhow!("no render target"))?;
        let [w, h] = target.size;
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let row = (w * 4).div_ceil(align) * align;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sinew readback"),
            size: u64::from(row * h),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &target.color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(h) },
            },
            wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        );
        queue.submit(Some(encoder.finish()));
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| anyhow::anyhow!("GPU poll: {e}"))?;
        rx.recv()?.map_err(|e| anyhow::anyhow!("mapping the readback buffer: {e}"))?;
        let data = slice.get_mapped_range().map_err(|e| anyhow::anyhow!("mapped range: {e:?}"))?;
        let mut pixels = Vec::with_capacity((w * h * 4) as usize);
        for y in 0..h {
            let start = (y * row) as usize;
            pixels.extend_from_slice(&data[start..start + (w * 4) as usize]);
        }
        drop(data);
        buffer.unmap();
        image::RgbaImage::from_raw(w, h, pixels).ok_or_else(|| anyhow::anyhow!("readback size mismatch"))
    }
}

/// The paint callback of the viewport: uploads the frame, renders it offscreen in `prepare`
/// and blits it in `paint`. The [`SceneGpu`] lives in egui-wgpu's callback resources.
pub struct ViewportCallback {
    /// The frame's vertices (the app's buffers, filled in place).
    pub scene: std::sync::Arc<std::sync::Mutex<SceneBuffers>>,
    /// The frame's uniforms.
    pub uniforms: Uniforms,
    /// Target size in physical pixels.
    pub size: [u32; 2],
}

impl egui_wgpu::CallbackTrait for ViewportCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen_descriptor: &egui_wgpu::ScreenDescriptor,
        egui_encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(gpu) = resources.get_mut::<SceneGpu>() {
            gpu.ensure_target(device, self.size);
            let scene = self.scene.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            gpu.upload(device, queue, &scene, &self.uniforms);
            gpu.render(egui_encoder);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        if let Some(gpu) = resources.get::<SceneGpu>() {
            gpu.blit(render_pass);
        }
    }
}

/// Renders `scene` offscreen at `size` pixels on a fresh headless device (GL backend first,
/// as on a CPU-only machine; any backend otherwise).
///
/// # Errors
/// No adapter or device, or a failed readback.
pub fn render_offscreen(scene: &SceneBuffers, uniforms: &Uniforms, size: [u32; 2]) -> anyhow::Result<image::RgbaImage> {
    render_offscreen_on(scene, uniforms, size, None)
}

/// [`render_offscreen`] on the given backends (`None`: `WGPU_BACKEND`, else all); tests pin GL.
///
/// # Errors
/// No adapter or device, or a failed readback.
pub fn render_offscreen_on(
    scene: &SceneBuffers,
    uniforms: &Uniforms,
    size: [u32; 2],
    backends: Option<wgpu::Backends>,
) -> anyhow::Result<image::RgbaImage> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    if let Some(b) = backends {
        desc.backends = b;
    }
    let instance = wgpu::Instance::new(desc);
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::default(),
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    }))
    .map_err(|e| anyhow::anyhow!("no GPU adapter (software GL or Vulkan is enough): {e}"))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default()))
        .map_err(|e| anyhow::anyhow!("no GPU device: {e}"))?;
    let mut gpu = SceneGpu::new(&device, None);
    gpu.ensure_target(&device, size);
    gpu.upload(&device, &queue, scene, uniforms);
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("screenshot") });
    gpu.render(&mut encoder);
    queue.submit(Some(encoder.finish()));
    gpu.read_target(&device, &queue)
}
