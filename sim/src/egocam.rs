//! The glasses' scene camera: egocentric frames with the lens distortion applied exactly, motion
//! blur and rolling shutter from the head's motion, and the camera's own colour response.
//!
//! The renderer only knows pinhole cameras. A distorted frame is rendered as a wider pinhole
//! image covering every ray of the wanted region, then remapped: each output pixel's ray comes
//! from [`CameraModel::unproject`] (the exact inverse of the rational model, tabled once per
//! camera) and is sampled bilinearly (colour) or nearest (ids) in the pinhole image.
//!
//! Time: a frame's stamp is the middle of its centre row's exposure. Row `v` is exposed for
//! `exposure_s` centred on `stamp + (v / height - 0.5) * readout_s` (rolling shutter). The frame is
//! the weighted sum of sub-frames rendered at head poses spread over that time span, as many as the
//! image motion needs (one per two pixels of motion, at most `max_subframes`), which gives motion
//! blur as in the paper's Figure 11a. The id image (ground truth) is the one at the stamp.

use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::rng::SplitMix64;
use glam::DVec2;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::layout::Layout;
use crate::render::{Frame, Outputs, View};
use crate::scene::World;
use crate::wearer::Trial;

/// How to render a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoOptions {
    /// Sub-frames over the exposure and rolling shutter (off: one render at the stamp).
    pub motion: bool,
    /// White balance, exposure drift, vignetting and noise (off: the renderer's colours).
    pub sensor: bool,
    /// Most sub-frames per frame.
    pub max_subframes: u32,
    /// RGB noise standard deviation, 8-bit levels.
    pub rgb_noise: f64,
}

impl Default for EgoOptions {
    fn default() -> Self {
        Self { motion: true, sensor: true, max_subframes: 10, rgb_noise: 3.0 }
    }
}

/// What to render: a region of the frame stamped `stamp_ns` of `trial` on `layout`.
#[derive(Debug, Clone, Copy)]
pub struct Shot<'a> {
    /// The scene.
    pub layout: &'a Layout,
    /// The wearer's trial (head path, exposure, colour response).
    pub trial: &'a Trial,
    /// Frame stamp (middle of the centre row's exposure), ns.
    pub stamp_ns: i64,
    /// `[u0, v0, u1, v1)` in the full image; `None`: the whole frame.
    pub region: Option<[u32; 4]>,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
}

/// A rendered region of a scene-camera frame.
#[derive(Debug, Clone, Default)]
pub struct EgoFrame {
    /// Top-left pixel of the region in the full image.
    pub origin_px: [u32; 2],
    /// Region width, px.
    pub width_px: u32,
    /// Region height, px.
    pub height_px: u32,
    /// RGB, 8 bits per channel, row-major.
    pub rgb: Vec<u8>,
    /// Instance ids (renderer ids) at the stamp (the middle sub-frame; all rows at one time).
    pub ids: Vec<u32>,
    /// Sub-frames rendered.
    pub subframes: u32,
}

impl EgoFrame {
    /// The id at full-image pixel `(u, v)` (rounded), `None` outside the region.
    pub fn id_at(&self, u: f64, v: f64) -> Option<u32> {
        let (x, y) = (u.round() - f64::from(self.origin_px[0]), v.round() - f64::from(self.origin_px[1]));
        if x < 0.0 || y < 0.0 || x >= f64::from(self.width_px) || y >= f64::from(self.height_px) {
            return None;
        }
        self.ids.get(y as usize * self.width_px as usize + x as usize).copied()
    }
}

/// A scene camera with its ray table.
#[derive(Debug, Clone)]
pub struct Egocam {
    /// The camera (with distortion).
    pub camera: CameraModel,
    /// Undistorted normalised coordinates of every pixel (NaN outside the model's field).
    rays: Vec<[f32; 2]>,
}

impl Egocam {
    /// Table the rays of `camera`.
    pub fn new(camera: CameraModel) -> Self {
        let (w, h) = (camera.width_px as usize, camera.height_px as usize);
        let rays = (0..h)
            .into_par_iter()
            .flat_map_iter(|v| {
                (0..w).map(move |u| match camera.unproject(DVec2::new(u as f64, v as f64)) {
                    Some(r) => [r.x as f32, r.y as f32],
                    None => [f32::NAN; 2],
                })
            })
            .collect();
        Self { camera, rays }
    }

    /// Render `shot`: a region of one frame of a trial.
    #[cfg(feature = "render")]
    pub fn render(&self, world: &mut World, shot: &Shot<'_>, options: &EgoOptions) -> Result<EgoFrame> {
        pollster::block_on(self.render_async(world, shot, options))
    }

    /// [`Egocam::render`] without blocking (the browser build).
    pub async fn render_async(&self, world: &mut World, shot: &Shot<'_>, options: &EgoOptions) -> Result<EgoFrame> {
        let Shot { layout, trial, stamp_ns, region, noise_seed } = *shot;
        let (w, h) = (self.camera.width_px, self.camera.height_px);
        let [u0, v0, u1, v1] = region.unwrap_or([0, 0, w, h]);
        if u0 >= u1 || v0 >= v1 || u1 > w || v1 > h {
            return Err(Error::Gpu(format!("region {:?} outside the {w}x{h} scene camera", [u0, v0, u1, v1])));
        }
        let (lo, hi) = self.ray_bounds([u0, v0, u1, v1])?;
        // Row times, image motion over the exposure span and the sub-frames it needs: one per
        // two pixels of motion. Long blurs (16 px and more) hide detail at half resolution, so
        // their sub-frames are rendered at half the focal length.
        let ex = Exposure::new(trial, stamp_ns, h, [v0, v1], options);
        let full_f = self.camera.fx.min(self.camera.fy);
        let motion_px = if options.motion {
            let a = trial.head.base_from_glasses(ex.span[0]).matrix3.z_axis;
            let b = trial.head.base_from_glasses(ex.span[1]).matrix3.z_axis;
            libm::acos(a.dot(b).clamp(-1.0, 1.0)) * full_f
        } else {
            0.0
        };
        let n = ((motion_px / 2.0).ceil() as u32).clamp(1, options.max_subframes.max(1));
        let ex = Exposure { subframes: n, ..ex };
        let f = if motion_px >= 16.0 { 0.5 * full_f } else { full_f };
        // The pinhole window covering the region's rays (margin for bilinear).
        let pw = ((f64::from(hi[0] - lo[0]) * f).ceil() as u32 + 4).min(8192);
        let ph = ((f64::from(hi[1] - lo[1]) * f).ceil() as u32 + 4).min(8192);
        let win = Window {
            u0,
            v0,
            rw: u1 - u0,
            rh: v1 - v0,
            f,
            pcx: -f64::from(lo[0]) * f + 1.5,
            pcy: -f64::from(lo[1]) * f + 1.5,
        };
        let pinhole = CameraModel::pinhole(pw, ph, f, f, win.pcx, win.pcy)?;
        let base_view = World::view(layout);
        let items = world.draw_items(layout, None);
        let (rw, rh) = (win.rw, win.rh);
        let mut acc = vec![0f32; rw as usize * rh as usize * 3];
        let mut ids = vec![0u32; rw as usize * rh as usize];
        for j in 0..n {
            let tj = ex.span[0] + (f64::from(j) + 0.5) * ex.slice();
            let view = View { camera: pinhole, base_from_camera: trial.head.base_from_glasses(tj), ..base_view };
            // Ids (ground truth) are those at the stamp: from this render when it is at the stamp,
            // else from an id-only render below.
            let with_ids = n == 1 && (tj - ex.t).abs() < 1e-9;
            let sub = world
                .renderer
                .render_async(&view, &items, Outputs { color: true, geometry: false, ids: with_ids })
                .await?;
            let weights: Vec<f64> = (v0..v1).map(|v| ex.row_weight(v, j)).collect();
            self.accumulate(&sub, &win, &weights, with_ids, &mut acc, &mut ids);
        }
        if !(n == 1 && (ex.span[0] + 0.5 * ex.slice() - ex.t).abs() < 1e-9) {
            let view = View { camera: pinhole, base_from_camera: trial.head.base_from_glasses(ex.t), ..base_view };
            let sub = world.renderer.render_async(&view, &items, Outputs::IDS).await?;
            self.stamp_ids(&sub, &win, &mut ids);
        }
        let rgb = self.sensor_response(&acc, &win, trial, ex.t, options, noise_seed);
        Ok(EgoFrame { origin_px: [u0, v0], width_px: rw, height_px: rh, rgb, ids, subframes: n })
    }

    /// The box of the undistorted rays of `region` (`[u0, v0, u1, v1)`), normalised coordinates.
    fn ray_bounds(&self, region: [u32; 4]) -> Result<([f32; 2], [f32; 2])> {
        let [u0, v0, u1, v1] = region;
        let w = self.camera.width_px as usize;
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for v in v0..v1 {
            let row = v as usize * w;
            for r in self.rays.get(row + u0 as usize..row + u1 as usize).unwrap_or(&[]) {
                if r[0].is_finite() {
                    lo = [lo[0].min(r[0]), lo[1].min(r[1])];
                    hi = [hi[0].max(r[0]), hi[1].max(r[1])];
                }
            }
        }
        if !(lo[0].is_finite() && hi[0].is_finite()) {
            return Err(Error::Gpu(format!("region {region:?} holds no ray of the camera model")));
        }
        Ok((lo, hi))
    }

    /// Add sub-frame `sub`, weighted per row, into `acc` (bilinear in the pinhole image), and
    /// with `take_ids` copy its ids (nearest) into `ids`.
    fn accumulate(&self, sub: &Frame, win: &Window, weights: &[f64], take_ids: bool, acc: &mut [f32], ids: &mut [u32]) {
        let (sw, sh) = (sub.width_px as usize, sub.height_px as usize);
        let w = self.camera.width_px as usize;
        let rw = win.rw as usize;
        acc.par_chunks_mut(rw * 3).zip(ids.par_chunks_mut(rw)).enumerate().for_each(|(y, (acc_row, id_row))| {
            let wt = weights.get(y).copied().unwrap_or(0.0) as f32;
            let v = win.v0 as usize + y;
            for x in 0..rw {
                let Some(r) = self.rays.get(v * w + win.u0 as usize + x) else { continue };
                if !r[0].is_finite() {
                    continue;
                }
                let (px, py) = win.pinhole_px(r);
                if take_ids {
                    copy_id(id_row, x, &sub.ids, sw, sh, px, py);
                }
                if wt <= 0.0 {
                    continue;
                }
                let (fx0, fy0) = (px.floor(), py.floor());
                let (ax, ay) = ((px - fx0) as f32, (py - fy0) as f32);
                let (x0, y0) = (fx0 as usize, fy0 as usize);
                if x0 + 1 >= sw || y0 + 1 >= sh {
                    continue;
                }
                for c in 0..3 {
                    let at =
                        |xx: usize, yy: usize| f32::from(sub.rgb.get((yy * sw + xx) * 3 + c).copied().unwrap_or(0));
                    let top = at(x0, y0) * (1.0 - ax) + at(x0 + 1, y0) * ax;
                    let bottom = at(x0, y0 + 1) * (1.0 - ax) + at(x0 + 1, y0 + 1) * ax;
                    if let Some(o) = acc_row.get_mut(x * 3 + c) {
                        *o += wt * (top * (1.0 - ay) + bottom * ay);
                    }
                }
            }
        });
    }

    /// Copy the id image `sub` (rendered at the stamp) into `ids` (nearest).
    fn stamp_ids(&self, sub: &Frame, win: &Window, ids: &mut [u32]) {
        let (sw, sh) = (sub.width_px as usize, sub.height_px as usize);
        let w = self.camera.width_px as usize;
        ids.par_chunks_mut(win.rw as usize).enumerate().for_each(|(y, id_row)| {
            let v = win.v0 as usize + y;
            for x in 0..win.rw as usize {
                let Some(r) = self.rays.get(v * w + win.u0 as usize + x) else { continue };
                if r[0].is_finite() {
                    let (px, py) = win.pinhole_px(r);
                    copy_id(id_row, x, &sub.ids, sw, sh, px, py);
                }
            }
        });
    }

    /// The camera's colour response on the accumulated linear image `acc`: white balance,
    /// auto-exposure drift, vignetting, noise (all off without `options.sensor`); 8-bit RGB.
    fn sensor_response(
        &self,
        acc: &[f32],
        win: &Window,
        trial: &Trial,
        t: f64,
        options: &EgoOptions,
        noise_seed: u64,
    ) -> Vec<u8> {
        let gain = if options.sensor { trial.exposure_gain(t) } else { 1.0 };
        let wb = if options.sensor { trial.white_balance } else { [1.0; 3] };
        let (cx, cy) = (self.camera.cx, self.camera.cy);
        let r_max2 = cx * cx + cy * cy;
        let mut rng = SplitMix64::new(noise_seed);
        let mut rgb = vec![0u8; acc.len()];
        let rw = win.rw as usize;
        for y in 0..win.rh as usize {
            for x in 0..rw {
                let (du, dv) = (f64::from(win.u0) + x as f64 - cx, f64::from(win.v0) + y as f64 - cy);
                let vignette = if options.sensor { 1.0 - 0.3 * (du * du + dv * dv) / r_max2 } else { 1.0 };
                for c in 0..3 {
                    let i = (y * rw + x) * 3 + c;
                    let value = f64::from(acc.get(i).copied().unwrap_or(0.0));
                    let noise =
                        if options.sensor && options.rgb_noise > 0.0 { options.rgb_noise * rng.normal() } else { 0.0 };
                    let out = value * gain * wb.get(c).copied().unwrap_or(1.0) * vignette + noise;
                    if let Some(o) = rgb.get_mut(i) {
                        *o = out.round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
        rgb
    }
}

/// A region of the scene camera and the pinhole window rendered to cover its rays.
#[derive(Debug, Clone, Copy)]
struct Window {
    /// The region's top-left pixel and size in the scene camera, px.
    u0: u32,
    v0: u32,
    rw: u32,
    rh: u32,
    /// The pinhole's focal length and principal point, px.
    f: f64,
    pcx: f64,
    pcy: f64,
}

impl Window {
    /// Where the undistorted ray `r` (normalised coordinates) lands in the pinhole image.
    fn pinhole_px(&self, r: &[f32; 2]) -> (f64, f64) {
        (f64::from(r[0]) * self.f + self.pcx, f64::from(r[1]) * self.f + self.pcy)
    }
}

/// The exposure of a frame region under a rolling shutter: the stamp's time, the span of time
/// its rows see, and the sub-frames spread over it.
#[derive(Debug, Clone, Copy)]
struct Exposure {
    /// The stamp, s since the trial start.
    t: f64,
    /// Exposure and readout, s (0 without motion).
    exposure_s: f64,
    readout_s: f64,
    /// Image height, px (rows are read out over `readout_s`).
    height_px: u32,
    /// First and last moment any row of the region is exposed, s.
    span: [f64; 2],
    /// Sub-frames over the span.
    subframes: u32,
}

impl Exposure {
    /// The exposure of rows `rows` (`[v0, v1)`) of the frame stamped `stamp_ns` (one sub-frame
    /// until the caller sets more).
    fn new(trial: &Trial, stamp_ns: i64, height_px: u32, rows: [u32; 2], options: &EgoOptions) -> Self {
        let t = trial.t_of(stamp_ns);
        let (exposure_s, readout_s) = if options.motion { (trial.exposure_s, trial.readout_s) } else { (0.0, 0.0) };
        let mut ex = Self { t, exposure_s, readout_s, height_px, span: [0.0; 2], subframes: 1 };
        ex.span = [ex.row_t(rows[0]) - 0.5 * exposure_s, ex.row_t(rows[1] - 1) + 0.5 * exposure_s];
        ex
    }

    /// The middle of row `v`'s exposure, s.
    fn row_t(&self, v: u32) -> f64 {
        self.t + (f64::from(v) / f64::from(self.height_px) - 0.5) * self.readout_s
    }

    /// Each sub-frame's time slice, s.
    fn slice(&self) -> f64 {
        (self.span[1] - self.span[0]) / f64::from(self.subframes)
    }

    /// The weight of sub-frame `j` in row `v`: the overlap of its time slice with the row's
    /// exposure.
    fn row_weight(&self, v: u32, j: u32) -> f64 {
        if self.subframes == 1 {
            return 1.0;
        }
        let exp = self.exposure_s;
        let (a, b) = (self.row_t(v) - 0.5 * exp, self.row_t(v) + 0.5 * exp);
        let slice = self.slice();
        let (s0, s1) = (self.span[0] + f64::from(j) * slice, self.span[0] + f64::from(j + 1) * slice);
        let overlap = (b.min(s1) - a.max(s0)).max(0.0);
        if exp > 0.0 {
            overlap / exp
        } else {
            f64::from(u8::from(self.row_t(v) >= s0 && self.row_t(v) < s1))
        }
    }
}

/// Nearest-neighbour id lookup at pinhole pixel `(px, py)` into `row[x]`.
fn copy_id(row: &mut [u32], x: usize, ids: &[u32], width: usize, height: usize, px: f64, py: f64) {
    let (ix, iy) = (px.round(), py.round());
    if ix < 0.0 || iy < 0.0 || ix as usize >= width || iy as usize >= height {
        return;
    }
    if let (Some(d), Some(s)) = (row.get_mut(x), ids.get(iy as usize * width + ix as usize)) {
        *d = *s;
    }
}

/// A `side`-pixel square region centred on `(u, v)`, moved to lie inside the image. `None` if the
/// image is smaller than the square or the centre is not finite.
pub fn square_region(camera: &CameraModel, u: f64, v: f64, side: u32) -> Option<[u32; 4]> {
    if !(u.is_finite() && v.is_finite()) || side == 0 || side > camera.width_px || side > camera.height_px {
        return None;
    }
    let half = f64::from(side) / 2.0;
    let u0 = (u - half).round().clamp(0.0, f64::from(camera.width_px - side)) as u32;
    let v0 = (v - half).round().clamp(0.0, f64::from(camera.height_px - side)) as u32;
    Some([u0, v0, u0 + side, v0 + side])
}
