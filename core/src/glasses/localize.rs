//! Localising the glasses against the robot's objects (ours, beyond the paper), so the gaze ray
//! can be cast into the robot's superquadrics.
//!
//! Appearance alone cannot tell two look-alikes apart (two cereal boxes seen from their narrow
//! side are the same picture), and a gaze a few degrees off lands on the table beside the object.
//! Both are questions of *where*, which the robot knows: it has every object's 3D centre. The
//! glasses see several of those objects at once, and the IMU gives gravity in the scene camera's
//! frame. With gravity known the glasses' pose has four unknowns (yaw and the 3D position), so two
//! objects seen in the frame fix it ([`solve_two`], closed form) and the others check it.
//!
//! [`localize`] is a RANSAC over such pairs: object blobs in the glasses frame ([`find_blobs`],
//! the robot's table-colour model says what is not table), each with appearance distances to the
//! robot's objects; every pair of blobs with every pair of its best-matching objects gives a pose;
//! a pose scores the appearance agreement of the blobs that the robot's objects project onto; the
//! best is refined (Gauss-Newton on the reprojection error). [`gaze_geometry`] then measures, per
//! object, how far the gaze is from the superquadric's projected outline.
//!
//! Frames: `base` is z up (REP-103); the glasses' scene camera is an optical frame. Gravity is
//! given as the unit "down" vector in the camera frame (an IMU's accelerometer at rest, or the
//! rotation part of a tracked head pose).

use glam::{DAffine3, DMat3, DVec2, DVec3, Vec3Swizzles};
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::image::RgbImage;
use crate::matching::embed::{squared_distance, CropView, Embedder, Embedding};
use crate::robot::background::TableColourModel;
use crate::robot::superquadric::Superquadric;
use crate::Result;

/// A not-table blob of the glasses frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Blob {
    /// Centroid, full-frame px.
    pub centroid_px: [f64; 2],
    /// Area, full-frame px.
    pub area_px: u32,
    /// Bounding box `[u0, v0, u1, v1)`, full-frame px.
    pub box_px: [u32; 4],
}

/// Options of [`find_blobs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobOptions {
    /// Work on every `step`-th pixel in each direction.
    pub step: u32,
    /// Smaller blobs are noise, full-frame px.
    pub min_area_px: u32,
    /// Larger blobs (as a share of the frame) are the room, not an object.
    pub max_area_fraction: f32,
    /// Blobs touching the frame's border are dropped (their centroid is not the object's).
    pub drop_border: bool,
    /// At most this many blobs (the largest).
    pub max_blobs: usize,
    /// Opening radius on the `step` grid, cells.
    pub open_cells: u32,
    /// Closing radius after the opening (rare-colour mode), cells; 0: none. (2, with an opening
    /// of 1 and 800 px blobs, localised fewer trials more precisely and lost top-1 on seeds
    /// 6000: docs/BENCHMARKS.md.)
    pub close_cells: u32,
    /// Over 0: objects are the colours rarer than this share of the frame (the robot's
    /// table-colour model is not used); 0: what that model calls not table, inside the table.
    pub rare_fraction: f32,
}

impl Default for BlobOptions {
    fn default() -> Self {
        Self {
            step: 2,
            min_area_px: 1200,
            max_area_fraction: 0.08,
            drop_border: true,
            max_blobs: 12,
            open_cells: 2,
            close_cells: 0,
            rare_fraction: 0.004,
        }
    }
}

/// The object mask [`find_blobs`] works on, on the `step` grid, opened: the colours rare in the
/// frame ([`BlobOptions::rare_fraction`]), or what the robot's table-colour model calls not table
/// inside the hull of the table. `(mask, width, height)`; empty for a bad frame, or without a
/// model when one is needed.
pub fn object_mask(frame: &RgbImage, model: Option<&TableColourModel>, opts: &BlobOptions) -> (Vec<bool>, u32, u32) {
    let step = opts.step.max(1);
    let (w, h) = (frame.width_px.div_ceil(step), frame.height_px.div_ceil(step));
    if w == 0 || h == 0 || frame.data.len() < (frame.width_px * frame.height_px * 3) as usize {
        return (Vec::new(), 0, 0);
    }
    let mut small = Vec::with_capacity((w * h * 3) as usize);
    for v in 0..h {
        for u in 0..w {
            let i = ((v * step * frame.width_px + u * step) * 3) as usize;
            small.extend_from_slice(&frame.data[i..i + 3]);
        }
    }
    let Ok(small) = RgbImage::new(w, h, small) else { return (Vec::new(), 0, 0) };
    let (wu, hu) = (w as usize, h as usize);
    if opts.rare_fraction > 0.0 {
        let fg = rare_colours(&small, opts.rare_fraction);
        let r = opts.open_cells as usize;
        let opened = dilate(&erode(&fg, wu, hu, r), wu, hu, r);
        // Closing: the rare parts of one object (a jar's lid and label) join up.
        let c = opts.close_cells as usize;
        return if c == 0 { (opened, w, h) } else { (erode(&dilate(&opened, wu, hu, c), wu, hu, c), w, h) };
    }
    let Some(model) = model else { return (Vec::new(), 0, 0) };
    let fg = model.foreground(&small, 0.0);
    // Objects only inside the table: the convex hull of the largest 8-connected table region
    // (the room behind it is not table either, and objects at the far edge would join it).
    let table: Vec<bool> = fg.iter().map(|&f| !f).collect();
    // Opened first: specks of table colour in the room would join up 8-connected. A cloth
    // whose squares meet only at their corners does not survive the opening; then the raw mask.
    let r = opts.open_cells as usize;
    let opened = dilate(&erode(&table, wu, hu, r), wu, hu, r);
    let inside = Some(table_hull_rows(&opened, wu, hu))
        .filter(|rows| rows.iter().any(|(a, b)| a <= b))
        .unwrap_or_else(|| table_hull_rows(&table, wu, hu));
    // No table region at all (a cloth that breaks up at this resolution): the whole frame.
    let whole = !inside.iter().any(|(a, b)| a <= b);
    let fg: Vec<bool> = (0..wu * hu)
        .map(|i| {
            let (u, v) = ((i % wu) as f64, i / wu);
            fg[i] && (whole || inside.get(v).is_some_and(|&(a, b)| u >= a && u <= b))
        })
        .collect();
    // Opening: specks and thin lines (a checked cloth's far squares, edges) are not objects.
    let fg = dilate(&erode(&fg, wu, hu, r), wu, hu, r);
    (fg, w, h)
}

/// The cells [`find_blobs`] worked on: the object mask on the `step` grid (cell `(u, v)` is pixel
/// `(u * step, v * step)`) and which of its cells belong to a returned blob.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlobMap {
    /// [`object_mask`].
    pub mask: Vec<bool>,
    /// Cells of the returned blobs.
    pub blob_cells: Vec<bool>,
    /// Grid width, cells.
    pub width: u32,
    /// Grid height, cells.
    pub height: u32,
    /// Pixels per cell in each direction.
    pub step: u32,
}

/// Object blobs of a glasses frame: 4-connected components of [`object_mask`], without specks,
/// the room (too large) and blobs cut by the frame's edge. Largest first.
pub fn find_blobs(frame: &RgbImage, model: Option<&TableColourModel>, opts: &BlobOptions) -> Vec<Blob> {
    find_blobs_with_map(frame, model, opts).0
}

/// [`find_blobs`], with the cells it found them in.
pub fn find_blobs_with_map(
    frame: &RgbImage,
    model: Option<&TableColourModel>,
    opts: &BlobOptions,
) -> (Vec<Blob>, BlobMap) {
    let step = opts.step.max(1);
    let (fg, w, h) = object_mask(frame, model, opts);
    if fg.is_empty() {
        return (Vec::new(), BlobMap { step, ..BlobMap::default() });
    }
    let (labels, areas) = crate::base::image::components(&fg, w as usize, h as usize);
    let n = areas.len();
    let (mut su, mut sv) = (vec![0.0f64; n], vec![0.0f64; n]);
    let mut boxes = vec![[u32::MAX, u32::MAX, 0, 0]; n];
    let mut border = vec![false; n];
    for v in 0..h {
        for u in 0..w {
            let l = labels[(v * w + u) as usize];
            if l == crate::base::image::NONE {
                continue;
            }
            let l = l as usize;
            su[l] += f64::from(u);
            sv[l] += f64::from(v);
            let b = &mut boxes[l];
            b[0] = b[0].min(u);
            b[1] = b[1].min(v);
            b[2] = b[2].max(u + 1);
            b[3] = b[3].max(v + 1);
            border[l] |= u == 0 || v == 0 || u + 1 == w || v + 1 == h;
        }
    }
    let cell = u64::from(step) * u64::from(step);
    let max_area = (f64::from(opts.max_area_fraction) * f64::from(frame.width_px) * f64::from(frame.height_px)) as u64;
    let mut blobs: Vec<(u32, Blob)> = (0..n)
        .filter(|&l| {
            let a = areas[l] as u64 * cell;
            a >= u64::from(opts.min_area_px) && a <= max_area && !(opts.drop_border && border[l])
        })
        .map(|l| {
            let a = areas[l] as f64;
            let s = f64::from(step);
            let blob = Blob {
                centroid_px: [su[l] / a * s, sv[l] / a * s],
                area_px: (areas[l] as u64 * cell).min(u64::from(u32::MAX)) as u32,
                box_px: [
                    boxes[l][0] * step,
                    boxes[l][1] * step,
                    (boxes[l][2] * step).min(frame.width_px),
                    (boxes[l][3] * step).min(frame.height_px),
                ],
            };
            (l as u32, blob)
        })
        .collect();
    blobs.sort_by_key(|b| std::cmp::Reverse(b.1.area_px));
    blobs.truncate(opts.max_blobs);
    let mut kept = vec![false; n];
    for (l, _) in &blobs {
        kept[*l as usize] = true;
    }
    let blob_cells = labels.iter().map(|&l| l != crate::base::image::NONE && kept[l as usize]).collect();
    let map = BlobMap { mask: fg, blob_cells, width: w, height: h, step };
    (blobs.into_iter().map(|b| b.1).collect(), map)
}

/// Pixels of a colour that is rare in the frame: the table (and the room) fill most of it, each
/// object a little. A 3 x 3 box blur first (sensor noise), then CIELAB bins of 5 x 8 x 8 units;
/// a pixel is rare when its bin holds under `fraction` of the frame. Shading spreads a real
/// object over many bins; a flat-coloured one larger than `fraction` of the frame, or one the
/// colour of the cloth, is missed (and the parts of an object in common colours: a box's white
/// face on a white-checked cloth).
fn rare_colours(image: &RgbImage, fraction: f32) -> Vec<bool> {
    let (w, h) = (image.width_px as usize, image.height_px as usize);
    let lut = crate::base::image::srgb_lut();
    const NL: usize = 20;
    const NAB: usize = 32;
    let bin = |lab: [f32; 3]| {
        let q = |x: f32, lo: f32, width: f32, n: usize| (((x - lo) / width).floor().max(0.0) as usize).min(n - 1);
        (q(lab[0], 0.0, 5.0, NL) * NAB + q(lab[1], -128.0, 8.0, NAB)) * NAB + q(lab[2], -128.0, 8.0, NAB)
    };
    let bins: Vec<usize> = (0..w * h)
        .map(|i| {
            let (u, v) = (i % w, i / w);
            let mut acc = [0u32; 3];
            let mut n = 0;
            for y in v.saturating_sub(1)..=(v + 1).min(h - 1) {
                for x in u.saturating_sub(1)..=(u + 1).min(w - 1) {
                    let p = image.pixel(x as u32, y as u32);
                    for c in 0..3 {
                        acc[c] += u32::from(p[c]);
                    }
                    n += 1;
                }
            }
            bin(crate::base::image::lab_from_srgb(acc.map(|a| (a / n) as u8), &lut))
        })
        .collect();
    let mut count = vec![0u32; NL * NAB * NAB];
    for &b in &bins {
        count[b] += 1;
    }
    let limit = fraction * (w * h) as f32;
    bins.iter().map(|&b| (count[b] as f32) < limit).collect()
}

/// Per row, the `[u_min, u_max]` span of the convex hull of the largest 8-connected component
/// of `table` (`(1, 0)`, empty, for rows it misses; all empty without a table).
fn table_hull_rows(table: &[bool], w: usize, h: usize) -> Vec<(f64, f64)> {
    let empty = vec![(1.0, 0.0); h];
    let mut labels = vec![u32::MAX; table.len()];
    let mut best: Option<(usize, u32)> = None;
    let mut stack = Vec::new();
    let mut next = 0u32;
    for start in 0..table.len() {
        if !table[start] || labels[start] != u32::MAX {
            continue;
        }
        let mut area = 0usize;
        labels[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            area += 1;
            let (u, v) = ((i % w) as i64, (i / w) as i64);
            for dv in -1..=1i64 {
                for du in -1..=1i64 {
                    let (x, y) = (u + du, v + dv);
                    if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                        continue;
                    }
                    let j = y as usize * w + x as usize;
                    if table[j] && labels[j] == u32::MAX {
                        labels[j] = next;
                        stack.push(j);
                    }
                }
            }
        }
        if best.is_none_or(|b| area > b.0) {
            best = Some((area, next));
        }
        next += 1;
    }
    let Some((area, label)) = best else { return empty };
    if area < table.len() / 50 {
        return empty;
    }
    let points: Vec<DVec2> =
        (0..table.len()).filter(|&i| labels[i] == label).map(|i| DVec2::new((i % w) as f64, (i / w) as f64)).collect();
    let hull = crate::robot::hull::convex_hull(&points);
    if hull.len() < 3 {
        return empty;
    }
    (0..h)
        .map(|v| {
            let y = v as f64;
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..hull.len() {
                let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
                if (a.y - y) * (b.y - y) > 0.0 {
                    continue;
                }
                let x = if (b.y - a.y).abs() < 1e-12 {
                    lo = lo.min(a.x.min(b.x));
                    hi = hi.max(a.x.max(b.x));
                    continue;
                } else {
                    a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x)
                };
                lo = lo.min(x);
                hi = hi.max(x);
            }
            if lo <= hi {
                (lo, hi)
            } else {
                (1.0, 0.0)
            }
        })
        .collect()
}

/// Binary erosion by a `(2r+1)^2` box (separable; outside the image counts as set).
fn erode(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    box_filter(m, w, h, r, true)
}

/// Binary dilation by a `(2r+1)^2` box.
fn dilate(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    box_filter(m, w, h, r, false)
}

/// `all` (erosion) or any (dilation) over the box, rows then columns.
fn box_filter(m: &[bool], w: usize, h: usize, r: usize, all: bool) -> Vec<bool> {
    if r == 0 {
        return m.to_vec();
    }
    let pass = |src: &[bool], len: usize, count: usize, at: &dyn Fn(usize, usize) -> usize| {
        let mut out = vec![false; src.len()];
        for line in 0..count {
            for k in 0..len {
                let (a, b) = (k.saturating_sub(r), (k + r).min(len - 1));
                let mut acc = all;
                for j in a..=b {
                    let x = src[at(line, j)];
                    if all && !x {
                        acc = false;
                        break;
                    }
                    if !all && x {
                        acc = true;
                        break;
                    }
                }
                out[at(line, k)] = acc;
            }
        }
        out
    };
    let rows = pass(m, w, h, &|line, k| line * w + k);
    pass(&rows, h, w, &|line, k| k * w + line)
}

/// The rotation from the camera frame to a gravity-levelled frame (z up, x the camera's forward
/// axis made horizontal). `None` for a zero or non-finite gravity, or a camera looking straight
/// up or down.
pub fn levelling(gravity_in_camera: DVec3) -> Option<DMat3> {
    let up = (-gravity_in_camera).try_normalize()?;
    let forward = DVec3::Z - up * up.z;
    let x = forward.try_normalize().filter(|_| forward.length() > 1e-3)?;
    let y = up.cross(x);
    Some(DMat3::from_cols(x, y, up).transpose())
}

/// `base_from_camera` from yaw `psi` about `base` z, the levelling rotation and the camera's
/// position.
fn pose_from(psi: f64, levelling: &DMat3, t: DVec3) -> DAffine3 {
    DAffine3::from_mat3_translation(DMat3::from_rotation_z(psi) * *levelling, t)
}

/// The glasses' poses that put `points[0]` and `points[1]` (`base`, m) on the levelled rays
/// `rays[0]` and `rays[1]` (the pixel rays turned by [`levelling`]): closed form, up to two.
/// Both points must be below the camera (rays pointing down); returns the camera position and yaw.
pub fn solve_two(rays: [DVec3; 2], points: [DVec3; 2]) -> Vec<(DVec3, f64)> {
    let mut out = Vec::new();
    let horizontal = |d: DVec3| d.xy().length();
    let (ha, hb) = (horizontal(rays[0]), horizontal(rays[1]));
    if rays[0].z >= -1e-6 || rays[1].z >= -1e-6 || ha < 1e-9 || hb < 1e-9 {
        return out;
    }
    // Horizontal distance to point i at camera height u: rho_i = k_i (u - z_i).
    let (ka, kb) = (ha / -rays[0].z, hb / -rays[1].z);
    let (aa, ab) = (rays[0].y.atan2(rays[0].x), rays[1].y.atan2(rays[1].x));
    let c = (ab - aa).cos();
    let (za, zb) = (points[0].z, points[1].z);
    let d2 = (points[1].xy() - points[0].xy()).length_squared();
    // Law of cosines in the horizontal triangle: d^2 = rho_a^2 + rho_b^2 - 2 rho_a rho_b cos.
    let qa = ka * ka + kb * kb - 2.0 * ka * kb * c;
    let qb = -2.0 * ka * ka * za - 2.0 * kb * kb * zb + 2.0 * ka * kb * c * (za + zb);
    let qc = ka * ka * za * za + kb * kb * zb * zb - 2.0 * ka * kb * c * za * zb - d2;
    let mut roots = Vec::new();
    if qa.abs() < 1e-12 {
        if qb.abs() > 1e-12 {
            roots.push(-qc / qb);
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let s = disc.sqrt();
            roots.push((-qb + s) / (2.0 * qa));
            roots.push((-qb - s) / (2.0 * qa));
        }
    }
    for u in roots {
        if !u.is_finite() || u <= za.max(zb) + 1e-3 {
            continue;
        }
        let pa = DVec2::from_angle(aa) * (ka * (u - za));
        let pb = DVec2::from_angle(ab) * (kb * (u - zb));
        let (local, world) = (pb - pa, points[1].xy() - points[0].xy());
        if local.length() < 1e-9 {
            continue;
        }
        let psi = world.y.atan2(world.x) - local.y.atan2(local.x);
        let cxy = points[0].xy() - DVec2::from_angle(psi).rotate(pa);
        out.push((DVec3::new(cxy.x, cxy.y, u), psi));
    }
    out
}

/// One of the robot's objects as a landmark: its centre and the radius of its bounding sphere
/// (`base`, m). A blob may show only part of an object (a box's lid, a jar's label), so the
/// radius sets how far from the projected centre a blob may lie.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// Centre, m.
    pub center_m: DVec3,
    /// Bounding radius, m.
    pub radius_m: f64,
}

impl Landmark {
    /// The landmark of a superquadric (its largest semi-axis as the radius).
    pub fn of(sq: &Superquadric) -> Self {
        Self { center_m: sq.center_m, radius_m: sq.size_m.iter().copied().fold(0.0, f64::max) }
    }
}

/// Options of [`localize`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizeOptions {
    /// Hypotheses pair each blob with its this many best-matching objects.
    pub candidates: usize,
    /// A projected object centre within this of a blob's centroid (or within half the blob's
    /// size, whichever is larger) is on it, px.
    pub inlier_px: f64,
    /// A pose needs this many blobs explained.
    pub min_inliers: usize,
    /// A blob is on an object whose projected centre is within this share of the object's
    /// projected bounding radius (when that is more than [`Self::inlier_px`]).
    pub radius_share: f64,
    /// Appearance distance scale: a blob-object pair weighs `exp(-d / scale)`.
    pub distance_scale: f32,
    /// The camera must be this far above the highest matched object centre, and at most this
    /// far, m. (A seated wearer's eyes are some 0.4 m above a table's objects, a standing one's
    /// about 0.9 m; most wrong poses on generated scenes are outside 0.6-1.1 m, but a tighter
    /// default is not measured yet.)
    pub height_range_m: [f64; 2],
}

impl Default for LocalizeOptions {
    fn default() -> Self {
        Self {
            candidates: 3,
            inlier_px: 35.0,
            min_inliers: 3,
            radius_share: 0.7,
            distance_scale: 0.3,
            height_range_m: [0.05, 1.5],
        }
    }
}

/// The glasses' pose found by [`localize`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GlassesPose {
    /// `base_from_camera` (the scene camera's optical frame).
    #[serde(skip)]
    pub base_from_camera: DAffine3,
    /// Camera position in `base`, m.
    pub position_m: [f64; 3],
    /// (blob index, object index) pairs that agree with the pose.
    pub matches: Vec<(usize, usize)>,
    /// RMS reprojection error of the matches, px.
    pub rms_px: f64,
    /// Sum of the matches' appearance weights.
    pub score: f64,
}

/// A scored pose: agreement, pose, (blob, object) matches.
type Hypothesis = (f64, DAffine3, Vec<(usize, usize)>);

/// Where the glasses are: RANSAC over pairs of blob-object matches ([`solve_two`]), scored by
/// the appearance weights of the blobs the objects project onto, refined on the inliers.
///
/// `blobs` are centroids (px), `distances[b][o]` the appearance distance of blob `b` to object
/// `o`, `objects` the robot's object centres (`base`, m), `gravity_in_camera` the unit down
/// vector. `None` when gravity is unusable, there are fewer than two blobs or objects, or no pose
/// explains [`LocalizeOptions::min_inliers`] blobs.
pub fn localize(
    camera: &CameraModel,
    gravity_in_camera: DVec3,
    blobs: &[Blob],
    distances: &[Vec<f32>],
    objects: &[Landmark],
    opts: &LocalizeOptions,
) -> Option<GlassesPose> {
    localize_ranked(camera, gravity_in_camera, blobs, distances, objects, opts, 1)
        .into_iter()
        .next()
        .filter(|p| p.matches.len() >= opts.min_inliers)
}

/// The `keep` best hypotheses of [`localize`]'s RANSAC with distinct matches, best first, each
/// refined, whatever their number of matches. Empty where [`localize`] gives `None` for want of
/// gravity, blobs or objects.
pub fn localize_ranked(
    camera: &CameraModel,
    gravity_in_camera: DVec3,
    blobs: &[Blob],
    distances: &[Vec<f32>],
    objects: &[Landmark],
    opts: &LocalizeOptions,
    keep: usize,
) -> Vec<GlassesPose> {
    let Some(level) = levelling(gravity_in_camera) else { return Vec::new() };
    if blobs.len() < 2 || objects.len() < 2 || distances.len() != blobs.len() {
        return Vec::new();
    }
    if distances.iter().any(|d| d.len() != objects.len()) {
        return Vec::new();
    }
    let rays: Vec<Option<DVec3>> = blobs
        .iter()
        .map(|b| camera.unproject(DVec2::from(b.centroid_px)).and_then(|r| (level * r).try_normalize()))
        .collect();
    let ranked: Vec<Vec<usize>> = distances
        .iter()
        .map(|d| {
            let mut idx: Vec<usize> = (0..d.len()).collect();
            idx.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
            idx.truncate(opts.candidates.max(1));
            idx
        })
        .collect();
    let weight = |b: usize, o: usize| f64::from((-distances[b][o] / opts.distance_scale.max(1e-6)).exp());
    let mut all: Vec<Hypothesis> = Vec::new();
    for i in 0..blobs.len() {
        for j in i + 1..blobs.len() {
            let (Some(ri), Some(rj)) = (rays[i], rays[j]) else { continue };
            for &oi in &ranked[i] {
                for &oj in &ranked[j] {
                    if oi == oj {
                        continue;
                    }
                    for (t, psi) in solve_two([ri, rj], [objects[oi].center_m, objects[oj].center_m]) {
                        let top = objects[oi].center_m.z.max(objects[oj].center_m.z);
                        if t.z - top < opts.height_range_m[0] || t.z - top > opts.height_range_m[1] {
                            continue;
                        }
                        let pose = pose_from(psi, &level, t);
                        let (score, matches) = agreement(camera, &pose, blobs, objects, opts, &weight);
                        all.push((score, pose, matches));
                    }
                }
            }
        }
    }
    // Best first; of equal scores the first found (as a running maximum would keep it).
    all.sort_by(|a, b| b.0.total_cmp(&a.0));
    // Distinct in their matches before refinement (the same pose found from other pairs) and
    // after it (two poses that refine to the same).
    let key = |m: &[(usize, usize)]| {
        let mut k = m.to_vec();
        k.sort_unstable();
        k
    };
    let (mut tried, mut kept) = (Vec::new(), Vec::new());
    let mut out = Vec::new();
    for (_, pose, matches) in all {
        if out.len() >= keep.max(1) {
            break;
        }
        let k = key(&matches);
        if tried.contains(&k) {
            continue;
        }
        tried.push(k);
        // Refine on the inliers, then take the inliers of the refined pose.
        let refined = refine(camera, &level, &pose, blobs, objects, &matches).unwrap_or(pose);
        let (score, matches) = agreement(camera, &refined, blobs, objects, opts, &weight);
        let k = key(&matches);
        if kept.contains(&k) {
            continue;
        }
        kept.push(k);
        let camera_from_base = refined.inverse();
        let sq: f64 = matches
            .iter()
            .filter_map(|&(b, o)| {
                let p = camera.project(camera_from_base.transform_point3(objects[o].center_m))?;
                Some((p - DVec2::from(blobs[b].centroid_px)).length_squared())
            })
            .sum();
        out.push(GlassesPose {
            base_from_camera: refined,
            position_m: refined.translation.to_array(),
            rms_px: if matches.is_empty() { 0.0 } else { (sq / matches.len() as f64).sqrt() },
            matches,
            score,
        });
    }
    out
}

/// The appearance-weighted agreement of `pose` with the blobs: each object projected into the
/// frame claims the blob it lands on (one-to-one, heaviest pairs first). Returns the sum of the
/// weights and the (blob, object) pairs.
fn agreement(
    camera: &CameraModel,
    pose: &DAffine3,
    blobs: &[Blob],
    objects: &[Landmark],
    opts: &LocalizeOptions,
    weight: &impl Fn(usize, usize) -> f64,
) -> (f64, Vec<(usize, usize)>) {
    let camera_from_base = pose.inverse();
    let projected: Vec<Option<(DVec2, f64)>> = objects
        .iter()
        .map(|l| {
            let q = camera_from_base.transform_point3(l.center_m);
            let p = camera.project(q).filter(|p| camera.contains(*p))?;
            Some((p, opts.radius_share * l.radius_m * camera.fx / q.z))
        })
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (b, blob) in blobs.iter().enumerate() {
        let c = DVec2::from(blob.centroid_px);
        for (o, p) in projected.iter().enumerate() {
            if let Some((p, r)) = p {
                let reach = opts.inlier_px.max(0.5 * f64::from(blob.area_px).sqrt()).max(*r);
                let d = (*p - c).length();
                if d < reach {
                    // Closer is better too, so a pose that lands objects on blob centres wins ties.
                    pairs.push((weight(b, o) * (1.0 - 0.5 * d / reach), b, o));
                }
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut used_b, mut used_o) = (vec![false; blobs.len()], vec![false; objects.len()]);
    let mut score = 0.0;
    let mut matches = Vec::new();
    for (w, b, o) in pairs {
        if used_b[b] || used_o[o] {
            continue;
        }
        used_b[b] = true;
        used_o[o] = true;
        score += w;
        matches.push((b, o));
    }
    (score, matches)
}

/// Gauss-Newton on (yaw, position) over the matches' reprojection errors, gravity held fixed.
fn refine(
    camera: &CameraModel,
    level: &DMat3,
    pose: &DAffine3,
    blobs: &[Blob],
    objects: &[Landmark],
    matches: &[(usize, usize)],
) -> Option<DAffine3> {
    if matches.len() < 2 {
        return None;
    }
    // Recover yaw from the pose: its rotation is Rz(psi) * level.
    let rz = pose.matrix3 * level.transpose();
    let mut x = [rz.x_axis.y.atan2(rz.x_axis.x), pose.translation.x, pose.translation.y, pose.translation.z];
    let residuals = |x: &[f64; 4]| -> Option<Vec<f64>> {
        let inv = pose_from(x[0], level, DVec3::new(x[1], x[2], x[3])).inverse();
        let mut r = Vec::with_capacity(2 * matches.len());
        for &(b, o) in matches {
            let q = inv.transform_point3(objects[o].center_m);
            let p = camera.project(q)?;
            let c = DVec2::from(blobs[b].centroid_px);
            // A big object's blob may be any part of it: its residual counts for less.
            let s = 1.0 / (1.0 + objects[o].radius_m * camera.fx / q.z.max(1e-3) / 50.0);
            r.push((p.x - c.x) * s);
            r.push((p.y - c.y) * s);
        }
        Some(r)
    };
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut r = residuals(&x)?;
    let mut lambda = 1e-3;
    for _ in 0..15 {
        let mut jac = Vec::with_capacity(4);
        for k in 0..4 {
            let h = 1e-6;
            let mut xp = x;
            xp[k] += h;
            let rp = residuals(&xp)?;
            jac.push(rp.iter().zip(&r).map(|(a, b)| (a - b) / h).collect::<Vec<f64>>());
        }
        let mut jtj = [[0.0f64; 4]; 4];
        let mut jtr = [0.0f64; 4];
        for a in 0..4 {
            for b in 0..4 {
                jtj[a][b] = jac[a].iter().zip(&jac[b]).map(|(p, q)| p * q).sum();
            }
            jtr[a] = jac[a].iter().zip(&r).map(|(p, q)| p * q).sum();
        }
        let mut improved = false;
        for _ in 0..6 {
            let mut m = jtj;
            for (a, row) in m.iter_mut().enumerate() {
                row[a] *= 1.0 + lambda;
            }
            let Some(dx) = crate::base::linalg::cholesky_solve(&m, &jtr.map(|v| -v)) else { break };
            let xn = [x[0] + dx[0], x[1] + dx[1], x[2] + dx[2], x[3] + dx[3]];
            if let Some(rn) = residuals(&xn) {
                if cost(&rn) < cost(&r) {
                    x = xn;
                    r = rn;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Some(pose_from(x[0], level, DVec3::new(x[1], x[2], x[3])))
}

/// How the gaze relates to one object, given the glasses' pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GazeGeometry {
    /// The object's index in the input.
    pub object: usize,
    /// Distance from the gaze to the projected outline of the superquadric, px (0 inside it).
    pub distance_px: f64,
    /// Distance from the gaze to the centroid of the object's visible part, px.
    pub centre_distance_px: f64,
    /// RMS distance of the visible part's pixels from their centroid, px (its size in the image).
    pub spread_px: f64,
    /// Distance from the camera to the object's centre, m.
    pub range_m: f64,
}

/// For each superquadric (`base`), how far the gaze pixel is from the part of it the glasses at
/// `base_from_camera` see: its projected silhouette less the objects in front of it (per-pixel
/// depth order), 0 on it. Objects hidden or out of view get no entry.
pub fn gaze_geometry(
    camera: &CameraModel,
    base_from_camera: &DAffine3,
    gaze_px: DVec2,
    objects: &[Superquadric],
) -> Vec<GazeGeometry> {
    let camera_from_base = base_from_camera.inverse();
    let listed: Vec<(usize, Superquadric)> = objects.iter().copied().enumerate().collect();
    let opts = crate::robot::project::MaskOptions {
        mode: crate::robot::project::MaskMode::Projection,
        order: crate::robot::project::DepthOrder::PerPixel,
        eta_steps: 12,
        omega_steps: 24,
        margin_px: 0,
        ..crate::robot::project::MaskOptions::default()
    };
    let Ok(masks) = crate::robot::project::object_masks(&listed, camera, &camera_from_base, None, &opts) else {
        return Vec::new();
    };
    masks
        .iter()
        .filter(|m| m.visible_px > 0)
        .map(|m| {
            let b = m.crop_box_px;
            let bw = (b.u1 - b.u0) as usize;
            let (mut d2, mut sum, mut sum_sq, mut n) = (f64::INFINITY, DVec2::ZERO, 0.0, 0.0);
            for (i, _) in m.mask.iter().enumerate().filter(|(_, &on)| on) {
                let p = DVec2::new((b.u0 as usize + i % bw) as f64, (b.v0 as usize + i / bw) as f64);
                d2 = d2.min(p.distance_squared(gaze_px));
                sum += p;
                sum_sq += p.length_squared();
                n += 1.0;
            }
            let centroid = sum / n;
            GazeGeometry {
                object: m.id,
                distance_px: d2.sqrt(),
                centre_distance_px: centroid.distance(gaze_px),
                spread_px: (sum_sq / n - centroid.length_squared()).max(0.0).sqrt(),
                range_m: camera_from_base.transform_point3(objects[m.id].center_m).length(),
            }
        })
        .collect()
}

/// How well the robot's objects, seen from a pose, cover the objects of the glasses frame:
/// the convex outlines of the projected superquadrics ([`crate::robot::project::silhouette_outline`])
/// against the cells of a [`BlobMap`]. A pose that lands every object's centre on a blob can
/// still put a box where only its lid is seen; this measures the whole shapes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SilhouetteFit {
    /// Share of the outlines' cells in the frame that the object mask holds (0 without any).
    pub precision: f64,
    /// Share of the blobs' cells inside some outline (0 without blobs).
    pub recall: f64,
    /// Their harmonic mean.
    pub f1: f64,
}

/// [`SilhouetteFit`] of the superquadrics `objects` (`base`) seen by `camera` at
/// `base_from_camera`. All zero for an empty map or no object in view.
pub fn silhouette_fit(
    camera: &CameraModel,
    base_from_camera: &DAffine3,
    objects: &[Superquadric],
    map: &BlobMap,
) -> SilhouetteFit {
    let (w, h) = (map.width as usize, map.height as usize);
    if w == 0 || h == 0 || map.mask.len() != w * h || map.blob_cells.len() != w * h {
        return SilhouetteFit::default();
    }
    let camera_from_base = base_from_camera.inverse();
    let step = f64::from(map.step.max(1));
    let mut covered = vec![false; w * h];
    for sq in objects {
        let hull: Vec<DVec2> = crate::robot::project::silhouette_outline(sq, camera, &camera_from_base, 8)
            .iter()
            .map(|p| *p / step)
            .collect();
        fill_convex(&hull, w, h, &mut covered);
    }
    let (mut outline, mut on_mask, mut blob, mut blob_hit) = (0usize, 0usize, 0usize, 0usize);
    for ((&c, &m), &b) in covered.iter().zip(&map.mask).zip(&map.blob_cells) {
        outline += usize::from(c);
        on_mask += usize::from(c && m);
        blob += usize::from(b);
        blob_hit += usize::from(b && c);
    }
    let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let (precision, recall) = (share(on_mask, outline), share(blob_hit, blob));
    let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    SilhouetteFit { precision, recall, f1 }
}

/// Set the cells (centres at integer coordinates) inside the convex polygon `hull` (cells).
fn fill_convex(hull: &[DVec2], w: usize, h: usize, cells: &mut [bool]) {
    if hull.len() < 3 || hull.iter().any(|p| !p.is_finite()) {
        return;
    }
    let (lo, hi) = hull.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.y), b.max(p.y)));
    let (v0, v1) = (lo.ceil().max(0.0), hi.floor().min(h as f64 - 1.0));
    if v0 > v1 {
        return;
    }
    for v in v0 as usize..=v1 as usize {
        let y = v as f64;
        let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, p) in hull.iter().enumerate() {
            let q = hull[(k + 1) % hull.len()];
            if (p.y - y) * (q.y - y) > 0.0 {
                continue;
            }
            let x = if (q.y - p.y).abs() < 1e-12 {
                a = a.min(p.x.min(q.x));
                p.x.max(q.x)
            } else {
                p.x + (y - p.y) / (q.y - p.y) * (q.x - p.x)
            };
            a = a.min(x);
            b = b.max(x);
        }
        let (u0, u1) = (a.ceil().max(0.0), b.floor().min(w as f64 - 1.0));
        if u0 > u1 {
            continue;
        }
        cells[v * w + u0 as usize..=v * w + u1 as usize].fill(true);
    }
}

/// Options of [`locate_gaze`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocateOptions {
    /// Blobs of the glasses frame.
    pub blobs: BlobOptions,
    /// The RANSAC.
    pub localize: LocalizeOptions,
    /// Side of the crop around each blob, px (the glasses crop's side: what the network knows).
    pub crop_side_px: u32,
    /// The geometric term: an object's distance gets `weight * (min(d, cap_px) / scale_px)^2`
    /// added, `d` being the gaze's distance to the object's visible part ([`gaze_geometry`]).
    pub weight: f32,
    /// Distances above this count as this, px.
    pub cap_px: f32,
    /// Scale of the term, px.
    pub scale_px: f32,
    /// Choose the pose among the RANSAC's best hypotheses by how their objects' outlines cover
    /// the frame (`None`: the best by appearance agreement, checked by its matches alone).
    pub silhouette: Option<SilhouetteChoice>,
    /// Report this many of the RANSAC's best hypotheses, each with its [`SilhouetteFit`] and
    /// gaze geometry, in [`Located::alternatives`] (0: none; diagnostics and tuning).
    pub alternatives: usize,
}

impl Default for LocateOptions {
    /// Weight, cap and scale chosen on seeds 5000 and 6000 of occlusion200's spec, not on its
    /// own scenes (docs/BENCHMARKS.md, "Localising the glasses"): an object 30 px (2.3 degrees
    /// on Pupil Invisible) or more from the gaze pays 0.2, two-thirds of the network's
    /// same/different threshold; a look-alike tie is broken, a clear appearance match is not.
    fn default() -> Self {
        Self {
            blobs: BlobOptions::default(),
            localize: LocalizeOptions::default(),
            crop_side_px: crate::glasses::crop::GLASSES_CROP_PX,
            weight: 0.2,
            cap_px: 30.0,
            scale_px: 30.0,
            silhouette: Some(SilhouetteChoice::default()),
            alternatives: 0,
        }
    }
}

/// How [`locate_gaze`] chooses the glasses' pose among the RANSAC's best hypotheses
/// ([`localize_ranked`]) by their [`SilhouetteFit`]: the centroids the RANSAC fits say little
/// about where a box is when only its lid is seen, the whole outlines do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilhouetteChoice {
    /// The best this many hypotheses by appearance agreement are considered.
    pub hypotheses: usize,
    /// A hypothesis ranks by its agreement score plus this times its silhouette F1.
    pub weight: f64,
    /// A hypothesis that explains fewer blobs than [`LocalizeOptions::min_inliers`] but two
    /// (which [`solve_two`] fits exactly, so they check nothing) is admitted at this F1.
    pub two_blob_f1: f64,
}

impl Default for SilhouetteChoice {
    /// Chosen on seeds 5000 / 6000 / 7000 of occlusion200's spec (docs/BENCHMARKS.md, "Choosing
    /// the pose by its silhouettes"). Of hypotheses with an F1 of 0.7 or more 90 % are within
    /// 0.15 m of the true eye, of those under 0.4 2 %.
    fn default() -> Self {
        Self { hypotheses: 3, weight: 2.0, two_blob_f1: 0.5 }
    }
}

impl SilhouetteChoice {
    /// The chosen one of `ranked` (best first) with their `fits`: index, or `None` when none is
    /// admitted.
    pub fn choose(&self, ranked: &[GlassesPose], fits: &[SilhouetteFit], min_inliers: usize) -> Option<usize> {
        ranked
            .iter()
            .zip(fits)
            .enumerate()
            .take(self.hypotheses.max(1))
            .filter(|(_, (p, f))| p.matches.len() >= min_inliers || (p.matches.len() >= 2 && f.f1 >= self.two_blob_f1))
            .max_by(|a, b| {
                let key = |(p, f): (&GlassesPose, &SilhouetteFit)| p.score + self.weight * f.f1;
                // Of equal keys the earlier (better by agreement) one.
                key(a.1).total_cmp(&key(b.1)).then(b.0.cmp(&a.0))
            })
            .map(|(i, _)| i)
    }
}

impl LocateOptions {
    /// The geometric penalty of an object whose visible part is as `gaze` says (`None`: not
    /// seen, the cap).
    pub fn penalty(&self, gaze: Option<&GazeGeometry>) -> f32 {
        let d = gaze.map_or(self.cap_px, |g| (g.distance_px as f32).min(self.cap_px));
        self.weight * (d / self.scale_px.max(1e-6)).powi(2)
    }
}

/// What the glasses saw at a trigger, for [`locate_gaze`].
#[derive(Debug, Clone, Copy)]
pub struct GazeScene<'a> {
    /// The whole scene-camera frame at the trigger.
    pub frame: &'a RgbImage,
    /// The gaze in it, px.
    pub gaze_px: DVec2,
    /// Gravity in the scene camera's frame (unit, down).
    pub gravity_in_camera: DVec3,
    /// The scene camera.
    pub camera: &'a CameraModel,
}

/// What [`locate_gaze`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Located {
    /// Object blobs in the frame.
    pub blobs: usize,
    /// The glasses' pose, when found.
    pub pose: Option<GlassesPose>,
    /// Per object (input order), how the gaze relates to its visible part (`None`: no pose, or
    /// the object is out of view or hidden).
    pub gaze: Vec<Option<GazeGeometry>>,
    /// The RANSAC's best hypotheses ([`LocateOptions::alternatives`]; best first, whatever their
    /// matches).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub alternatives: Vec<Alternative>,
}

/// One of the RANSAC's hypotheses, with how it explains the frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alternative {
    /// The pose and its matches.
    pub pose: GlassesPose,
    /// How the objects' outlines cover the frame's objects from it.
    pub fit: SilhouetteFit,
    /// The gaze's geometry from it, per object (as [`Located::gaze`]).
    pub gaze: Vec<Option<GazeGeometry>>,
}

/// Where the gaze is among the robot's objects: blobs of the glasses frame, each cropped like a
/// glasses crop and embedded, matched by appearance to the robot's objects (`objects`:
/// superquadric in `base` and the cached robot embedding); the glasses' pose from those matches
/// and gravity ([`localize_ranked`], chosen among its best by [`LocateOptions::silhouette`]); the gaze's distance to each object's visible part
/// ([`gaze_geometry`]). `mask` is the table-colour model the glasses crops are masked with (the
/// embedder's choice, as for the gaze crops). Errors only when the embedder fails.
pub fn locate_gaze(
    scene: &GazeScene<'_>,
    objects: &[(Superquadric, &Embedding)],
    embedder: &dyn Embedder,
    mask: Option<&TableColourModel>,
    opts: &LocateOptions,
) -> Result<Located> {
    let frame = scene.frame;
    let (blobs, map) = find_blobs_with_map(frame, mask, &opts.blobs);
    let mut kept = Vec::with_capacity(blobs.len());
    let mut crops = Vec::with_capacity(blobs.len());
    for b in &blobs {
        let c = DVec2::from(b.centroid_px);
        if let Ok(bx) = crate::glasses::crop::glasses_crop_box(frame.width_px, frame.height_px, c, opts.crop_side_px) {
            kept.push(*b);
            crops.push(frame.cut(bx, |_, _| true));
        }
    }
    let masks: Vec<Option<Vec<bool>>> =
        crops.iter().map(|c| mask.map(|m| m.foreground(c, crate::robot::background::MIN_FOREGROUND))).collect();
    let views: Vec<CropView<'_>> =
        crops.iter().zip(&masks).map(|(image, m)| CropView { image, mask: m.as_deref() }).collect();
    let embeddings = if views.is_empty() { Vec::new() } else { embedder.embed_all(&views)? };
    let distances: Vec<Vec<f32>> =
        embeddings.iter().map(|g| objects.iter().map(|(_, r)| squared_distance(g, r)).collect()).collect();
    let landmarks: Vec<Landmark> = objects.iter().map(|(q, _)| Landmark::of(q)).collect();
    let quadrics: Vec<Superquadric> = objects.iter().map(|(q, _)| *q).collect();
    let gaze_of = |pose: &GlassesPose| {
        let mut gaze = vec![None; objects.len()];
        for g in gaze_geometry(scene.camera, &pose.base_from_camera, scene.gaze_px, &quadrics) {
            let object = g.object;
            gaze[object] = Some(g);
        }
        gaze
    };
    let considered = opts.silhouette.map_or(1, |c| c.hypotheses.max(1));
    let ranked = localize_ranked(
        scene.camera,
        scene.gravity_in_camera,
        &kept,
        &distances,
        &landmarks,
        &opts.localize,
        opts.alternatives.max(considered),
    );
    let fits: Vec<SilhouetteFit> = if opts.silhouette.is_some() || opts.alternatives > 0 {
        ranked.iter().map(|p| silhouette_fit(scene.camera, &p.base_from_camera, &quadrics, &map)).collect()
    } else {
        Vec::new()
    };
    let min_inliers = opts.localize.min_inliers;
    let chosen = match &opts.silhouette {
        Some(c) => c.choose(&ranked, &fits, min_inliers),
        None => ranked.first().filter(|p| p.matches.len() >= min_inliers).map(|_| 0),
    };
    let pose = chosen.map(|i| ranked[i].clone());
    let gaze = pose.as_ref().map_or_else(|| vec![None; objects.len()], gaze_of);
    let alternatives = ranked
        .iter()
        .zip(&fits)
        .take(opts.alternatives)
        .enumerate()
        .map(|(i, (p, f))| Alternative {
            fit: *f,
            gaze: if chosen == Some(i) { gaze.clone() } else { gaze_of(p) },
            pose: p.clone(),
        })
        .collect();
    Ok(Located { blobs: kept.len(), pose, gaze, alternatives })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> CameraModel {
        CameraModel::pupil_invisible()
    }

    /// A wearer standing 0.8 m from a table centre at 0.75 m, eyes at 1.55 m, looking down at it.
    fn truth() -> DAffine3 {
        let eye = DVec3::new(-0.1, 0.9, 1.55);
        let target = DVec3::new(0.6, 0.1, 0.8);
        let forward = (target - eye).normalize();
        let right = forward.cross(DVec3::Z).normalize();
        let down = forward.cross(right);
        // A little roll, as a head has.
        let (s, c) = (0.05f64.sin(), 0.05f64.cos());
        let (right, down) = (right * c + down * s, down * c - right * s);
        DAffine3::from_mat3_translation(DMat3::from_cols(right, down, forward), eye)
    }

    fn objects() -> Vec<Landmark> {
        centres().into_iter().map(|c| Landmark { center_m: c, radius_m: 0.04 }).collect()
    }

    fn centres() -> Vec<DVec3> {
        vec![
            DVec3::new(0.5, 0.0, 0.8),
            DVec3::new(0.7, 0.2, 0.82),
            DVec3::new(0.55, 0.3, 0.78),
            DVec3::new(0.8, -0.1, 0.85),
            DVec3::new(0.65, 0.05, 0.79),
        ]
    }

    fn gravity(pose: &DAffine3) -> DVec3 {
        pose.matrix3.transpose() * DVec3::NEG_Z
    }

    fn blob_at(p: DVec2) -> Blob {
        Blob { centroid_px: p.to_array(), area_px: 2000, box_px: [0, 0, 1, 1] }
    }

    #[test]
    fn two_points_give_the_true_pose_among_the_solutions() {
        let pose = truth();
        let level = levelling(gravity(&pose)).expect("test value");
        let inv = pose.inverse();
        let obj = centres();
        let ray = |p: DVec3| (level * inv.transform_point3(p)).normalize();
        let sols = solve_two([ray(obj[0]), ray(obj[1])], [obj[0], obj[1]]);
        assert!(!sols.is_empty());
        let best = sols.iter().map(|(t, _)| t.distance(pose.translation)).fold(f64::INFINITY, f64::min);
        assert!(best < 1e-9, "position error {best} m over {sols:?}");
        let (t, psi) = sols
            .iter()
            .min_by(|a, b| a.0.distance(pose.translation).total_cmp(&b.0.distance(pose.translation)))
            .expect("test value");
        let rebuilt = pose_from(*psi, &level, *t);
        assert!(rebuilt.matrix3.abs_diff_eq(pose.matrix3, 1e-9));
    }

    #[test]
    fn localize_finds_the_pose_through_outliers_and_look_alike_confusion() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let obj = objects();
        // Blobs at the projections (with a few px of centroid bias), plus two clutter blobs.
        let mut blobs: Vec<Blob> = obj
            .iter()
            .enumerate()
            .map(|(k, p)| {
                blob_at(
                    cam.project(inv.transform_point3(p.center_m)).expect("test value")
                        + DVec2::new(3.0 * k as f64, -4.0),
                )
            })
            .collect();
        blobs.push(blob_at(DVec2::new(100.0, 120.0)));
        blobs.push(blob_at(DVec2::new(900.0, 950.0)));
        // Appearance: blob k looks like object k, except 0 and 1 are look-alikes (both equally
        // close to both), and the clutter looks a little like object 3.
        let mut d = vec![vec![1.0f32; obj.len()]; blobs.len()];
        for (k, row) in d.iter_mut().enumerate().take(obj.len()) {
            row[k] = 0.1;
        }
        d[0][1] = 0.1;
        d[1][0] = 0.1;
        d[5][3] = 0.4;
        d[6][3] = 0.4;
        let found = localize(&cam, gravity(&pose), &blobs, &d, &obj, &LocalizeOptions::default()).expect("test value");
        let err = DVec3::from(found.position_m).distance(pose.translation);
        assert!(err < 0.02, "position off by {err} m");
        let mut m = found.matches.clone();
        m.sort_unstable();
        assert_eq!(m, vec![(0, 0), (1, 1), (2, 2), (3, 3), (4, 4)]);
        assert!(found.rms_px < 6.0, "{}", found.rms_px);
    }

    fn boxes() -> Vec<Superquadric> {
        centres()
            .into_iter()
            .map(|c| Superquadric {
                size_m: [0.04, 0.03, 0.06],
                shape: [0.2, 0.2],
                center_m: c,
                rotation: glam::DQuat::from_rotation_z(0.3),
            })
            .collect()
    }

    /// The map of a frame whose objects are exactly `objects` seen from `pose`.
    fn map_of(cam: &CameraModel, pose: &DAffine3, objects: &[Superquadric], step: u32) -> BlobMap {
        let (w, h) = (cam.width_px.div_ceil(step) as usize, cam.height_px.div_ceil(step) as usize);
        let mut cells = vec![false; w * h];
        let inv = pose.inverse();
        for sq in objects {
            let hull: Vec<DVec2> = crate::robot::project::silhouette_outline(sq, cam, &inv, 8)
                .iter()
                .map(|p| *p / f64::from(step))
                .collect();
            fill_convex(&hull, w, h, &mut cells);
        }
        BlobMap { mask: cells.clone(), blob_cells: cells, width: w as u32, height: h as u32, step }
    }

    #[test]
    fn a_convex_fill_covers_the_cells_inside_and_no_others() {
        let (w, h) = (20, 10);
        let mut cells = vec![false; w * h];
        // A diamond around (10, 5) with half-diagonals 4 (x) and 3 (y), one corner off the grid.
        let hull = [DVec2::new(14.0, 5.0), DVec2::new(10.0, 8.0), DVec2::new(6.0, 5.0), DVec2::new(10.0, 2.0)];
        fill_convex(&hull, w, h, &mut cells);
        for v in 0..h {
            for u in 0..w {
                let inside = (u as f64 - 10.0).abs() / 4.0 + (v as f64 - 5.0).abs() / 3.0 <= 1.0 + 1e-9;
                assert_eq!(cells[v * w + u], inside, "cell ({u}, {v})");
            }
        }
        let mut off = vec![false; w * h];
        fill_convex(&[DVec2::new(-5.0, -5.0), DVec2::new(-1.0, -5.0), DVec2::new(-1.0, -1.0)], w, h, &mut off);
        fill_convex(&[DVec2::new(0.0, 0.0), DVec2::new(f64::NAN, 1.0), DVec2::new(1.0, 1.0)], w, h, &mut off);
        assert!(off.iter().all(|c| !c), "a polygon off the grid or with a NaN corner fills nothing");
    }

    #[test]
    fn the_silhouettes_fit_the_true_pose_and_not_a_shifted_one() {
        let cam = camera();
        let pose = truth();
        let sq = boxes();
        let map = map_of(&cam, &pose, &sq, 2);
        let at_truth = silhouette_fit(&cam, &pose, &sq, &map);
        assert!(at_truth.f1 > 0.999, "{at_truth:?}");
        // 6 cm to the side, as the centroid-only search can be when it fits a box's lid.
        let mut moved = pose;
        moved.translation += pose.matrix3.x_axis * 0.06;
        let off = silhouette_fit(&cam, &moved, &sq, &map);
        assert!(off.f1 < 0.8 && off.f1 > 0.0, "{off:?}");
        // Only a part of each object seen (a lid, a label): recall stays full, precision drops.
        let mut partial = map.clone();
        let w = partial.width as usize;
        for (i, c) in partial.mask.iter_mut().enumerate() {
            *c &= (i / w).is_multiple_of(2);
        }
        partial.blob_cells = partial.mask.clone();
        let half = silhouette_fit(&cam, &pose, &sq, &partial);
        assert!((half.recall - 1.0).abs() < 1e-12 && (half.precision - 0.5).abs() < 0.05, "{half:?}");
        assert_eq!(silhouette_fit(&cam, &pose, &sq, &BlobMap::default()), SilhouetteFit::default());
    }

    #[test]
    fn ranked_hypotheses_start_with_localize_and_differ_in_their_matches() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let obj = objects();
        let blobs: Vec<Blob> =
            obj.iter().map(|p| blob_at(cam.project(inv.transform_point3(p.center_m)).expect("test value"))).collect();
        let mut d = vec![vec![1.0f32; obj.len()]; blobs.len()];
        for (k, row) in d.iter_mut().enumerate() {
            row[k] = 0.1;
        }
        let opts = LocalizeOptions::default();
        let best = localize(&cam, gravity(&pose), &blobs, &d, &obj, &opts).expect("test value");
        let ranked = localize_ranked(&cam, gravity(&pose), &blobs, &d, &obj, &opts, 5);
        assert!(ranked.len() > 1 && ranked.len() <= 5, "{}", ranked.len());
        assert_eq!(ranked[0], best);
        let keys: Vec<Vec<(usize, usize)>> = ranked
            .iter()
            .map(|p| {
                let mut m = p.matches.clone();
                m.sort_unstable();
                m
            })
            .collect();
        for (i, a) in keys.iter().enumerate() {
            assert!(keys[i + 1..].iter().all(|b| b != a), "hypothesis {i} repeats");
        }
        assert!(localize_ranked(&cam, DVec3::ZERO, &blobs, &d, &obj, &opts, 5).is_empty());
    }

    #[test]
    fn the_silhouette_choice_weighs_outlines_and_checks_two_blob_poses() {
        let hyp = |score: f64, n: usize| GlassesPose {
            base_from_camera: DAffine3::IDENTITY,
            position_m: [0.0; 3],
            matches: (0..n).map(|k| (k, k)).collect(),
            rms_px: 1.0,
            score,
        };
        let fit = |f1: f64| SilhouetteFit { precision: f1, recall: f1, f1 };
        let c = SilhouetteChoice::default();
        // The outlines outweigh a little agreement: 2.0 + 2 x 0.3 < 1.8 + 2 x 0.7.
        let ranked = [hyp(2.0, 3), hyp(1.8, 3), hyp(1.0, 4)];
        assert_eq!(c.choose(&ranked, &[fit(0.3), fit(0.7), fit(0.9)], 3), Some(1));
        // Only the first `hypotheses` count.
        assert_eq!(c.choose(&ranked, &[fit(0.3), fit(0.3), fit(1.0)], 3), Some(2));
        let none = SilhouetteChoice { hypotheses: 2, ..c };
        assert_eq!(none.choose(&ranked, &[fit(0.3), fit(0.3), fit(1.0)], 3), Some(0));
        // Two blobs check nothing by themselves: admitted only on their outlines.
        let two = [hyp(1.5, 2), hyp(1.2, 2)];
        assert_eq!(c.choose(&two, &[fit(0.45), fit(0.6)], 3), Some(1));
        assert_eq!(c.choose(&two, &[fit(0.45), fit(0.3)], 3), None);
        assert_eq!(c.choose(&[hyp(3.0, 1)], &[fit(1.0)], 3), None, "one blob is no pose");
        assert_eq!(c.choose(&[], &[], 3), None);
    }

    #[test]
    fn localize_refuses_what_it_cannot_check() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let obj = objects();
        let two: Vec<Blob> = obj[..2]
            .iter()
            .map(|p| blob_at(cam.project(inv.transform_point3(p.center_m)).expect("test value")))
            .collect();
        let d = vec![vec![0.1f32; obj.len()]; 2];
        // Two blobs always fit exactly, so nothing checks them.
        assert!(localize(&cam, gravity(&pose), &two, &d, &obj, &LocalizeOptions::default()).is_none());
        // Unusable gravity, mismatched distances.
        let blobs: Vec<Blob> =
            obj.iter().map(|p| blob_at(cam.project(inv.transform_point3(p.center_m)).expect("test value"))).collect();
        let d = vec![vec![0.1f32; obj.len()]; blobs.len()];
        assert!(localize(&cam, DVec3::ZERO, &blobs, &d, &obj, &LocalizeOptions::default()).is_none());
        assert!(localize(&cam, DVec3::new(f64::NAN, 0.0, 1.0), &blobs, &d, &obj, &LocalizeOptions::default()).is_none());
        assert!(localize(&cam, gravity(&pose), &blobs, &d[..3], &obj, &LocalizeOptions::default()).is_none());
    }

    #[test]
    fn gaze_geometry_is_zero_on_the_object_and_grows_off_it() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let sq = Superquadric::upright([0.03, 0.03, 0.05], [0.3, 1.0], DVec3::new(0.6, 0.1, 0.8), 0.0);
        let other = Superquadric::upright([0.03, 0.03, 0.05], [0.3, 1.0], DVec3::new(0.6, 0.3, 0.8), 0.0);
        let on = cam.project(inv.transform_point3(sq.center_m)).expect("test value");
        let g = gaze_geometry(&cam, &pose, on, &[sq, other]);
        assert_eq!(g.len(), 2);
        assert!(g[0].distance_px < 1.0, "{:?}", g[0]);
        assert!(g[1].distance_px > 50.0, "{:?}", g[1]);
        let off = gaze_geometry(&cam, &pose, on + DVec2::new(0.0, -150.0), &[sq]);
        assert!(off[0].distance_px > 50.0 && off[0].distance_px < 150.0, "{:?}", off[0]);
        assert!((g[0].range_m - sq.center_m.distance(pose.translation)).abs() < 1e-9);
        // The visible part's centroid is near the projected centre (the top and side it shows pull
        // it a little), and its spread is of the object's projected size: 3 cm by 5 cm at ~1 m.
        let size_px = 0.05 * cam.fx / g[0].range_m;
        assert!(g[0].centre_distance_px < 0.5 * size_px, "{:?}, size {size_px}", g[0]);
        assert!(g[0].spread_px > 0.2 * size_px && g[0].spread_px < size_px, "{:?}, size {size_px}", g[0]);
        assert!((off[0].centre_distance_px - 150.0).abs() < 0.5 * size_px, "{:?}", off[0]);
        assert!(off[0].centre_distance_px > off[0].distance_px);
    }

    /// A `w x h` image: `room` colour above row `horizon`, `table` below, and filled rectangles.
    fn scene_image(w: u32, h: u32, horizon: u32, rects: &[([u32; 4], [u8; 3])]) -> RgbImage {
        let mut data = Vec::with_capacity((w * h * 3) as usize);
        for v in 0..h {
            for u in 0..w {
                let mut c = if v < horizon { [90, 90, 100] } else { [150, 100, 60] };
                for (r, col) in rects {
                    if u >= r[0] && u < r[2] && v >= r[1] && v < r[3] {
                        c = *col;
                    }
                }
                data.extend_from_slice(&c);
            }
        }
        RgbImage::new(w, h, data).expect("test value")
    }

    #[test]
    fn blobs_are_the_objects_on_the_table_not_the_room_or_specks() {
        // Learn table (brown) against objects (red, blue) from a "robot" image.
        let robot = scene_image(100, 100, 0, &[([10, 10, 30, 30], [200, 30, 30]), ([50, 50, 70, 70], [30, 30, 200])]);
        let model = TableColourModel::learn(&robot, |i| {
            let p = robot.pixel((i % 100) as u32, (i / 100) as u32);
            Some(p == [150, 100, 60])
        })
        .expect("test value");
        // The glasses frame: room above row 100 (an unseen colour: foreground), a red object on
        // the table, a blue one standing at the far edge (it reaches into the room), a speck.
        let frame = scene_image(
            400,
            300,
            100,
            &[
                ([60, 150, 120, 230], [200, 30, 30]),
                ([250, 60, 320, 160], [30, 30, 200]),
                ([200, 250, 204, 254], [200, 30, 30]),
            ],
        );
        let blobs = find_blobs(
            &frame,
            Some(&model),
            &BlobOptions { min_area_px: 400, rare_fraction: 0.0, ..BlobOptions::default() },
        );
        assert_eq!(blobs.len(), 2, "{blobs:?}");
        let red = blobs.iter().find(|b| b.centroid_px[0] < 200.0).expect("test value");
        assert!((red.centroid_px[0] - 89.5).abs() < 3.0 && (red.centroid_px[1] - 189.5).abs() < 3.0, "{red:?}");
        // The blue one keeps the part inside the table (rows 100..160).
        let blue = blobs.iter().find(|b| b.centroid_px[0] > 200.0).expect("test value");
        assert!(blue.box_px[1] >= 98 && blue.box_px[3] <= 162, "{blue:?}");
    }

    #[test]
    fn rare_colours_are_objects_without_any_colour_model() {
        // A frame of table and room (common colours) with three small objects of their own
        // colours and a white one the colour of a cloth's squares (common, so not found).
        let mut rects = vec![
            ([100, 200, 130, 240], [200, 30, 30]),
            ([300, 180, 330, 240], [30, 160, 40]),
            ([500, 220, 560, 250], [230, 200, 40]),
            ([700, 200, 740, 260], [240, 240, 240]),
        ];
        for k in 0..12 {
            let u = 40 + 70 * k;
            rects.push(([u, 320, u + 50, 370], [240, 240, 240]));
        }
        let frame = scene_image(900, 500, 120, &rects);
        let blobs = find_blobs(&frame, None, &BlobOptions { min_area_px: 400, ..BlobOptions::default() });
        let mut xs: Vec<f64> = blobs.iter().map(|b| b.centroid_px[0]).collect();
        xs.sort_by(f64::total_cmp);
        assert_eq!(xs.len(), 3, "{blobs:?}");
        for (x, want) in xs.iter().zip([114.5, 314.5, 529.5]) {
            assert!((x - want).abs() < 3.0, "{x} vs {want}");
        }
        // The colour-model path needs its model.
        let none = BlobOptions { rare_fraction: 0.0, ..BlobOptions::default() };
        assert!(find_blobs(&frame, None, &none).is_empty());
    }

    #[test]
    fn gaze_geometry_gives_a_hidden_part_to_the_object_in_front() {
        let cam = camera();
        let pose = truth();
        let eye = pose.translation;
        // A small jar in front of a tall box on the same line of sight: the gaze on the jar is on
        // the box's silhouette too, but not on any part of the box the glasses see.
        let back = DVec3::new(0.7, 0.0, 0.85);
        let front = eye + (back - eye) * 0.8;
        let jar = Superquadric::upright([0.04, 0.04, 0.05], [0.3, 1.0], front, 0.0);
        let box_ = Superquadric::upright([0.05, 0.05, 0.10], [0.1, 0.1], back, 0.0);
        let inv = pose.inverse();
        let on = cam.project(inv.transform_point3(jar.center_m)).expect("test value");
        let g = gaze_geometry(&cam, &pose, on, &[jar, box_]);
        assert_eq!(g.len(), 2, "{g:?}");
        assert!(g[0].distance_px < 1.0, "{:?}", g[0]);
        assert!(g[1].distance_px > 5.0, "{:?}", g[1]);
    }
}
