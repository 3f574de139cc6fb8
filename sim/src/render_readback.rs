//! Reading rendered images back from the GPU: copies of the render targets into mappable buffers
//! (rows padded to wgpu's 256-byte alignment), then tight row-major images.

use crate::error::{Error, Result};

/// A rendered frame; images are row-major, top row first; empty where not requested.
#[derive(Debug, Clone, Default)]
pub struct Frame {
    /// Width, pixels.
    pub width_px: u32,
    /// Height, pixels.
    pub height_px: u32,
    /// RGB8, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis, m; 0 where nothing was drawn.
    pub depth_m: Vec<f32>,
    /// `|cos|` of the angle between the surface normal and the viewing ray; 0 where nothing.
    pub cos_incidence: Vec<f32>,
    /// Instance ids ([`crate::render::ID_NONE`], object ids, [`crate::render::ID_TABLE`],
    /// [`crate::render::ID_ROOM`]).
    pub ids: Vec<u32>,
}

/// The copies of one render in flight: per target (colour, geometry, ids), its buffer, padded
/// row length and bytes per pixel, or `None` when not requested.
pub(crate) struct Readback {
    reads: Vec<Option<(wgpu::Buffer, u32, u32)>>,
    width: u32,
    height: u32,
}

impl Readback {
    /// Record copies of the wanted `targets` (`(wanted, texture, bytes per pixel)`) into `encoder`.
    pub(crate) fn copy(
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        targets: [(bool, &wgpu::Texture, u32); 3],
        width: u32,
        height: u32,
    ) -> Self {
        let mut reads = Vec::new();
        for (want, tex, bpp) in targets {
            if !want {
                reads.push(None);
                continue;
            }
            let row = (width * bpp).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
            let buf = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: u64::from(row) * u64::from(height),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            });
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: tex,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(height),
                    },
                },
                wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            );
            reads.push(Some((buf, row, bpp)));
        }
        Self { reads, width, height }
    }

    /// Wait for the submitted copies and unpack them into a [`Frame`]. Natively the poll waits
    /// for them; in the browser the mappings resolve from its event loop, awaited here.
    pub(crate) async fn finish(self, device: &wgpu::Device) -> Result<Frame> {
        let Self { reads, width, height } = self;
        let mut mapped = Vec::new();
        for (buf, _, _) in reads.iter().flatten() {
            let (tx, rx) = futures_channel::oneshot::channel::<std::result::Result<(), wgpu::BufferAsyncError>>();
            buf.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
            mapped.push(rx);
        }
        crate::render_device::wait_for(device, &mut mapped).await?;
        let mut frame = Frame { width_px: width, height_px: height, ..Default::default() };
        let n = (width * height) as usize;
        for (slot, read) in reads.into_iter().enumerate() {
            let Some((buf, row, bpp)) = read else { continue };
            let data = buf.slice(..).get_mapped_range().map_err(|e| Error::Gpu(format!("map: {e:?}")))?;
            let tight = (width * bpp) as usize;
            let rows = data.chunks_exact(row as usize).map(|r| r.get(..tight).unwrap_or(&[]));
            match slot {
                0 => {
                    frame.rgb.reserve(n * 3);
                    for r in rows {
                        for px in r.chunks_exact(4) {
                            frame.rgb.extend_from_slice(px.get(..3).unwrap_or(&[0, 0, 0]));
                        }
                    }
                }
                1 => {
                    frame.depth_m.reserve(n);
                    frame.cos_incidence.reserve(n);
                    for r in rows {
                        for px in r.chunks_exact(8) {
                            let f: [f32; 2] = bytemuck::pod_read_unaligned(px);
                            frame.depth_m.push(f[0]);
                            frame.cos_incidence.push(f[1]);
                        }
                    }
                }
                _ => {
                    frame.ids.reserve(n);
                    for r in rows {
                        for px in r.chunks_exact(4) {
                            frame.ids.push(bytemuck::pod_read_unaligned::<u32>(px));
                        }
                    }
                }
            }
        }
        Ok(frame)
    }
}
