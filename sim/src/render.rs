//! The wgpu renderer: RGB, linear depth, incidence and per-pixel instance ids in one pass.
//!
//! Headless: renders into textures and reads them back. Any wgpu adapter works; on a machine
//! without a GPU it runs on Mesa's lavapipe (Vulkan on the CPU, Debian package
//! `mesa-vulkan-drivers`). The camera is an exact pinhole: pixel `(u, v)` of the image is the
//! projection `u = fx x / z + cx` of an optical-frame point, as in `core::camera`.

use bytemuck::{Pod, Zeroable};
use gazepick_core::base::camera::CameraModel;
use glam::{DAffine3, Mat4, Vec3};
use wgpu::util::DeviceExt;

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::render_readback::Readback;

pub use crate::render_readback::Frame;

/// The WGSL source of the scene shader (validated by naga in the tests).
pub const SCENE_WGSL: &str = include_str!("shaders/scene.wgsl");

/// Instance id of pixels that show nothing rendered.
pub const ID_NONE: u32 = 0;
/// Instance id of the table.
pub const ID_TABLE: u32 = 0xffff;
/// Instance id of the floor and walls.
pub const ID_ROOM: u32 = 0xfffe;

const NEAR_M: f32 = 0.05;
const FAR_M: f32 = 30.0;
const UNIFORM_STRIDE: u64 = 256;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    clip_from_base: [[f32; 4]; 4],
    eye: [f32; 4],
    forward: [f32; 4],
    light: [f32; 4],
    params: [f32; 4],
    table_color: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ObjectUniform {
    base_from_object: [[f32; 4]; 4],
    size: [f32; 4],
    lid: [f32; 4],
    bottom: [f32; 4],
    color: [f32; 4],
    ids: [u32; 4],
}

/// How a draw item is coloured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Material {
    /// A catalog object's label texture (layer), lid and bottom colours, gloss.
    Label {
        /// Texture layer (catalog index).
        layer: u32,
        /// Lid colour, linear `[0, 1]`.
        lid: [f32; 3],
        /// Bottom colour.
        bottom: [f32; 3],
        /// Specular strength.
        gloss: f32,
    },
    /// The table, with the scene's table texture.
    Table,
    /// Flat colour (floor, walls).
    Flat([f32; 3]),
}

/// Which mesh a draw item uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshRef {
    /// The mesh of catalog object `i` (see [`Renderer::upload_meshes`]).
    Object(usize),
    /// The unit box `[-1, 1]^3`, scaled by the transform.
    UnitBox,
}

/// One thing to draw.
#[derive(Debug, Clone, Copy)]
pub struct DrawItem {
    /// Mesh.
    pub mesh: MeshRef,
    /// `base_from_object`, may scale (boxes).
    pub base_from_object: Mat4,
    /// Semi-axes for the label mapping, m.
    pub size_m: Vec3,
    /// Instance id written to the id image.
    pub id: u32,
    /// Colouring.
    pub material: Material,
}

/// Per-scene view and light parameters.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// Intrinsics and image size (distortion is ignored: the renderer is an ideal pinhole).
    pub camera: CameraModel,
    /// `base_from_camera`, optical frame.
    pub base_from_camera: DAffine3,
    /// Unit vector towards the light, `base` frame.
    pub light_dir: Vec3,
    /// Directional intensity.
    pub light_intensity: f32,
    /// Ambient intensity.
    pub ambient: f32,
    /// Table texture: 0 wood, 1 cloth, 2 plain.
    pub table_texture: u32,
    /// Table colour, `[0, 1]`.
    pub table_color: [f32; 3],
}

/// Which images to read back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    /// RGB.
    pub color: bool,
    /// Depth and incidence.
    pub geometry: bool,
    /// Instance ids.
    pub ids: bool,
}

impl Outputs {
    /// Everything.
    pub const ALL: Self = Self { color: true, geometry: true, ids: true };
    /// Only the id image (visibility checks).
    pub const IDS: Self = Self { color: false, geometry: false, ids: true };
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    count: u32,
}

struct Targets {
    width: u32,
    height: u32,
    color: wgpu::Texture,
    geometry: wgpu::Texture,
    ids: wgpu::Texture,
    depth: wgpu::Texture,
}

/// The headless renderer. Create once and reuse: the device, pipeline, meshes and textures live
/// as long as it does.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::RenderPipeline,
    ids_pipeline: wgpu::RenderPipeline,
    frame_layout: wgpu::BindGroupLayout,
    object_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    labels: Option<wgpu::TextureView>,
    meshes: Vec<GpuMesh>,
    unit_box: GpuMesh,
    targets: Option<Targets>,
    /// Adapter name and backend, for logs and benchmarks.
    pub adapter: String,
    /// WebGL2: the offscreen canvas' surface the adapter's context belongs to.
    _surface: Option<wgpu::Surface<'static>>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer").field("adapter", &self.adapter).field("meshes", &self.meshes.len()).finish()
    }
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth (m) and incidence as f32 bit patterns (`bitcast` in the shader): integer targets are
/// colour-renderable everywhere, float ones in WebGL2 only with `EXT_color_buffer_float`. Cleared
/// to 0, the bits of 0.0.
const GEOMETRY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg32Uint;
const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

fn upload(device: &wgpu::Device, mesh: &Mesh, label: &str) -> GpuMesh {
    let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::cast_slice(&mesh.vertices),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::cast_slice(&mesh.indices),
        usage: wgpu::BufferUsages::INDEX,
    });
    GpuMesh { vertices, indices, count: mesh.indices.len() as u32 }
}

/// `clip_from_optical` for an ideal pinhole: pixel centres at `+0.5` in framebuffer coordinates,
/// image `v` down = NDC `y` up, z in `[0, 1]` between `near` and `far`.
pub fn clip_from_optical(camera: &CameraModel) -> Mat4 {
    let (w, h) = (camera.width_px as f32, camera.height_px as f32);
    let (fx, fy, cx, cy) = (camera.fx as f32, camera.fy as f32, camera.cx as f32, camera.cy as f32);
    let (n, f) = (NEAR_M, FAR_M);
    Mat4::from_cols_array(&[
        2.0 * fx / w,
        0.0,
        0.0,
        0.0,
        0.0,
        -2.0 * fy / h,
        0.0,
        0.0,
        2.0 * (cx + 0.5) / w - 1.0,
        1.0 - 2.0 * (cy + 0.5) / h,
        f / (f - n),
        1.0,
        0.0,
        0.0,
        -f * n / (f - n),
        0.0,
    ])
}

/// The frame's uniform: projection, eye, light and table of `view`.
fn camera_uniform(view: &View) -> CameraUniform {
    let optical_from_base = view.base_from_camera.inverse();
    let clip_from_base = clip_from_optical(&view.camera) * Mat4::from(optical_from_base.as_affine3a());
    let eye = view.base_from_camera.translation.as_vec3();
    let forward = view.base_from_camera.matrix3.z_axis.as_vec3();
    CameraUniform {
        clip_from_base: clip_from_base.to_cols_array_2d(),
        eye: eye.extend(1.0).to_array(),
        forward: forward.extend(0.0).to_array(),
        light: view.light_dir.extend(view.light_intensity).to_array(),
        params: [view.ambient, view.table_texture as f32, 0.0, 0.0],
        table_color: [view.table_color[0], view.table_color[1], view.table_color[2], 1.0],
    }
}

/// Every item's uniform, each at a `UNIFORM_STRIDE` offset (dynamic offsets; at least one slot).
fn object_uniforms(items: &[DrawItem]) -> Vec<u8> {
    let mut object_bytes = vec![0u8; (items.len().max(1) as u64 * UNIFORM_STRIDE) as usize];
    for (k, item) in items.iter().enumerate() {
        let (material, layer, lid, bottom, gloss, color) = match item.material {
            Material::Label { layer, lid, bottom, gloss } => (0u32, layer, lid, bottom, gloss, [0.0; 3]),
            Material::Table => (1, 0, [0.0; 3], [0.0; 3], 0.15, [0.0; 3]),
            Material::Flat(c) => (2, 0, [0.0; 3], [0.0; 3], 0.0, c),
        };
        let u = ObjectUniform {
            base_from_object: item.base_from_object.to_cols_array_2d(),
            size: item.size_m.extend(gloss).to_array(),
            lid: [lid[0], lid[1], lid[2], 1.0],
            bottom: [bottom[0], bottom[1], bottom[2], 1.0],
            color: [color[0], color[1], color[2], 1.0],
            ids: [item.id, material, layer, 0],
        };
        let off = k * UNIFORM_STRIDE as usize;
        if let Some(slot) = object_bytes.get_mut(off..off + std::mem::size_of::<ObjectUniform>()) {
            slot.copy_from_slice(bytemuck::bytes_of(&u));
        }
    }
    object_bytes
}

impl Renderer {
    /// Create a renderer on the first adapter wgpu finds (hardware first, then software).
    #[cfg(feature = "render")]
    pub fn new() -> Result<Self> {
        pollster::block_on(Self::new_async())
    }

    /// [`Renderer::new`] without blocking: what the browser build calls (WebGPU where the
    /// browser has it, else WebGL2 on an offscreen canvas).
    pub async fn new_async() -> Result<Self> {
        let crate::render_device::Gpu { adapter, limits, surface } = crate::render_device::adapter().await?;
        let info = adapter.get_info();
        let adapter_name = format!("{} ({:?}, {})", info.name, info.backend, info.driver);
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("gazepick-sim"),
                required_features: wgpu::Features::empty(),
                required_limits: limits.using_resolution(adapter.limits()),
                ..Default::default()
            })
            .await
            .map_err(|e| Error::Gpu(format!("request_device on {adapter_name}: {e}")))?;

        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SCENE_WGSL.into()),
        });
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("object"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<ObjectUniform>() as u64),
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&frame_layout), Some(&object_layout)],
            immediate_size: 0,
        });
        let target = |format| Some(wgpu::ColorTargetState { format, blend: None, write_mask: wgpu::ColorWrites::ALL });
        let make_pipeline = |label: &str, fs: &str, targets: &[Option<wgpu::ColorTargetState>]| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<crate::mesh::Vertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: Some(wgpu::Face::Back),
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let pipeline =
            make_pipeline("scene", "fs_main", &[target(COLOR_FORMAT), target(GEOMETRY_FORMAT), target(ID_FORMAT)]);
        let ids_pipeline = make_pipeline("ids", "fs_ids", &[target(ID_FORMAT)]);
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("labels"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let unit_box = upload(&device, &crate::mesh::box_mesh(Vec3::ONE), "unit box");
        Ok(Self {
            device,
            queue,
            pipeline,
            ids_pipeline,
            frame_layout,
            object_layout,
            sampler,
            labels: None,
            meshes: Vec::new(),
            unit_box,
            targets: None,
            adapter: adapter_name,
            _surface: surface,
        })
    }

    /// Upload the catalog's meshes (index = catalog index, for [`MeshRef::Object`]).
    pub fn upload_meshes(&mut self, meshes: &[&Mesh]) {
        self.meshes = meshes.iter().enumerate().map(|(i, m)| upload(&self.device, m, &format!("object {i}"))).collect();
    }

    /// Upload label textures (`width x height` RGBA8 each, one layer per catalog object).
    pub fn upload_labels(&mut self, width: u32, height: u32, layers: &[Vec<u8>]) -> Result<()> {
        let expected = (width * height * 4) as usize;
        if layers.is_empty() || layers.iter().any(|l| l.len() != expected) {
            return Err(Error::Gpu(format!("label textures must be {width}x{height} RGBA8 ({expected} bytes) each")));
        }
        let size = wgpu::Extent3d { width, height, depth_or_array_layers: layers.len() as u32 };
        let data: Vec<u8> = layers.concat();
        let texture = self.device.create_texture_with_data(
            &self.queue,
            &wgpu::TextureDescriptor {
                label: Some("labels"),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8Unorm,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            &data,
        );
        self.labels = Some(texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        }));
        Ok(())
    }

    fn ensure_targets(&mut self, width: u32, height: u32) {
        if self.targets.as_ref().is_some_and(|t| t.width == width && t.height == height) {
            return;
        }
        let make = |format, label| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        self.targets = Some(Targets {
            width,
            height,
            color: make(COLOR_FORMAT, "color"),
            geometry: make(GEOMETRY_FORMAT, "geometry"),
            ids: make(ID_FORMAT, "ids"),
            depth: make(DEPTH_FORMAT, "depth"),
        });
    }

    /// Record the scene pass: every item into the colour, geometry and id targets (`ids_only`:
    /// the unshaded pipeline into the id target alone, for visibility checks). `groups`: the
    /// frame's and the objects' bind groups.
    fn draw(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        t: &Targets,
        items: &[DrawItem],
        ids_only: bool,
        groups: [&wgpu::BindGroup; 2],
    ) -> Result<()> {
        let views = [&t.color, &t.geometry, &t.ids].map(|x| x.create_view(&Default::default()));
        let depth_view = t.depth.create_view(&Default::default());
        fn clear(v: &wgpu::TextureView, c: wgpu::Color) -> Option<wgpu::RenderPassColorAttachment<'_>> {
            Some(wgpu::RenderPassColorAttachment {
                view: v,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Clear(c), store: wgpu::StoreOp::Store },
            })
        }
        let grey = wgpu::Color { r: 0.5, g: 0.5, b: 0.5, a: 1.0 };
        // Id images alone (visibility checks) take the unshaded pipeline and one target.
        let full = [
            clear(&views[0], grey),
            clear(&views[1], wgpu::Color::TRANSPARENT),
            clear(&views[2], wgpu::Color::TRANSPARENT),
        ];
        let single = [clear(&views[2], wgpu::Color::TRANSPARENT)];
        let attachments: &[Option<wgpu::RenderPassColorAttachment<'_>>] = if ids_only { &single } else { &full };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: attachments,
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &depth_view,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(if ids_only { &self.ids_pipeline } else { &self.pipeline });
        pass.set_bind_group(0, groups[0], &[]);
        for (k, item) in items.iter().enumerate() {
            let mesh = match item.mesh {
                MeshRef::Object(i) => self.meshes.get(i).ok_or_else(|| Error::Gpu(format!("no mesh {i} uploaded")))?,
                MeshRef::UnitBox => &self.unit_box,
            };
            pass.set_bind_group(1, groups[1], &[(k as u64 * UNIFORM_STRIDE) as u32]);
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..mesh.count, 0, 0..1);
        }
        Ok(())
    }

    /// Render `items` from `view` and read back the requested images.
    #[cfg(feature = "render")]
    pub fn render(&mut self, view: &View, items: &[DrawItem], outputs: Outputs) -> Result<Frame> {
        pollster::block_on(self.render_async(view, items, outputs))
    }

    /// [`Renderer::render`] without blocking (the browser build awaits the readback).
    pub async fn render_async(&mut self, view: &View, items: &[DrawItem], outputs: Outputs) -> Result<Frame> {
        let (width, height) = (view.camera.width_px, view.camera.height_px);
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(Error::Gpu(format!("image size {width}x{height} outside 1..=8192")));
        }
        let Some(labels) = self.labels.as_ref() else {
            return Err(Error::Gpu("render before upload_labels".into()));
        };
        let cam = camera_uniform(view);
        let cam_buf = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("camera"),
            contents: bytemuck::bytes_of(&cam),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let object_bytes = object_uniforms(items);
        let obj_buf = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("objects"),
            contents: &object_bytes,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let frame_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &self.frame_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: cam_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(labels) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(&self.sampler) },
            ],
        });
        let object_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("object"),
            layout: &self.object_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &obj_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<ObjectUniform>() as u64),
                }),
            }],
        });
        self.ensure_targets(width, height);
        let Some(t) = self.targets.as_ref() else {
            return Err(Error::Gpu("render targets".into()));
        };
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("scene") });
        self.draw(&mut encoder, t, items, outputs == Outputs::IDS, [&frame_group, &object_group])?;
        let readback = Readback::copy(
            &self.device,
            &mut encoder,
            [(outputs.color, &t.color, 4), (outputs.geometry, &t.geometry, 8), (outputs.ids, &t.ids, 4)],
            width,
            height,
        );
        self.queue.submit([encoder.finish()]);
        readback.finish(&self.device).await
    }
}
