//! Object blobs of the glasses frame: what is not table (the robot's table colours, or rare
//! colours without them), split into blobs with their colours.

use glam::DVec2;
use serde::Serialize;

use crate::base::image::RgbImage;
use crate::robot::background::TableColourModel;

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

/// A mask over the cells of a frame (`BlobOptions::step` pixels a side), row-major.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CellMask {
    /// One flag per cell: not table.
    pub cells: Vec<bool>,
    /// Cells per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

/// The object mask [`find_blobs`] works on, on the `step` grid, opened: the colours rare in the
/// frame ([`BlobOptions::rare_fraction`]), or what the robot's table-colour model calls not table
/// inside the hull of the table. `(mask, width, height)`; empty for a bad frame, or without a
/// model when one is needed.
pub fn object_mask(frame: &RgbImage, model: Option<&TableColourModel>, opts: &BlobOptions) -> CellMask {
    let step = opts.step.max(1);
    let (w, h) = (frame.width_px.div_ceil(step), frame.height_px.div_ceil(step));
    if w == 0 || h == 0 || frame.data.len() < (frame.width_px * frame.height_px * 3) as usize {
        return CellMask::default();
    }
    let mut small = Vec::with_capacity((w * h * 3) as usize);
    for v in 0..h {
        for u in 0..w {
            let i = ((v * step * frame.width_px + u * step) * 3) as usize;
            small.extend_from_slice(&frame.data[i..i + 3]);
        }
    }
    let Ok(small) = RgbImage::new(w, h, small) else { return CellMask::default() };
    let (wu, hu) = (w as usize, h as usize);
    if opts.rare_fraction > 0.0 {
        let fg = rare_colours(&small, opts.rare_fraction);
        let r = opts.open_cells as usize;
        let opened = dilate(&erode(&fg, wu, hu, r), wu, hu, r);
        // Closing: the rare parts of one object (a jar's lid and label) join up.
        let c = opts.close_cells as usize;
        let cells = if c == 0 { opened } else { erode(&dilate(&opened, wu, hu, c), wu, hu, c) };
        return CellMask { cells, width: w, height: h };
    }
    let Some(model) = model else { return CellMask::default() };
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
    CellMask { cells: fg, width: w, height: h }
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
    let CellMask { cells: fg, width: w, height: h } = object_mask(frame, model, opts);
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
pub(super) fn rare_colours(image: &RgbImage, fraction: f32) -> Vec<bool> {
    let (w, h) = (image.width_px as usize, image.height_px as usize);
    let lut = crate::base::image::srgb_lut();
    const NL: usize = 20;
    const NAB: usize = 32;
    let bin = |lab: [f32; 3]| {
        let q = |x: f32, lo: f32, width: f32, n: usize| (((x - lo) / width).floor().max(0.0) as usize).min(n - 1);
        (q(lab[0], 0.0, 5.0, NL) * NAB + q(lab[1], -128.0, 8.0, NAB)) * NAB + q(lab[2], -128.0, 8.0, NAB)
    };
    // The 3 x 3 box sums (clipped at the borders), rows then columns.
    let mut rows = vec![[0u32; 3]; w * h];
    for v in 0..h {
        for u in 0..w {
            let mut acc = [0u32; 3];
            for x in u.saturating_sub(1)..=(u + 1).min(w - 1) {
                let p = image.pixel(x as u32, v as u32);
                for c in 0..3 {
                    acc[c] += u32::from(p[c]);
                }
            }
            rows[v * w + u] = acc;
        }
    }
    // Blurred colours repeat (the table, an object's flat face): their bins are remembered in a
    // direct-mapped cache keyed by the colour itself, so the result is exactly the uncached one.
    let mut cache = vec![u64::MAX; 1 << 16];
    let bins: Vec<usize> = (0..w * h)
        .map(|i| {
            let (u, v) = (i % w, i / w);
            let (y0, y1) = (v.saturating_sub(1), (v + 1).min(h - 1));
            let n = ((y1 - y0 + 1) * ((u + 1).min(w - 1) - u.saturating_sub(1) + 1)) as u32;
            let mut acc = [0u32; 3];
            for y in y0..=y1 {
                let r = rows[y * w + u];
                for c in 0..3 {
                    acc[c] += r[c];
                }
            }
            let rgb = acc.map(|a| (a / n) as u8);
            let key = u32::from(rgb[0]) << 16 | u32::from(rgb[1]) << 8 | u32::from(rgb[2]);
            let slot = ((key.wrapping_mul(0x9E37_79B1)) >> 16) as usize;
            let entry = cache[slot];
            if entry >> 16 == u64::from(key) {
                return (entry & 0xffff) as usize;
            }
            let b = bin(crate::base::image::lab_from_srgb(rgb, &lut));
            cache[slot] = u64::from(key) << 16 | b as u64;
            b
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
pub(super) fn table_hull_rows(table: &[bool], w: usize, h: usize) -> Vec<(f64, f64)> {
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
pub(super) fn erode(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    box_filter(m, w, h, r, true)
}

/// Binary dilation by a `(2r+1)^2` box.
pub(super) fn dilate(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    box_filter(m, w, h, r, false)
}

/// `all` (erosion) or any (dilation) over the box, rows then columns.
pub(super) fn box_filter(m: &[bool], w: usize, h: usize, r: usize, all: bool) -> Vec<bool> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// [`rare_colours`] as first written: the 3 x 3 blur and the CIELAB bin of every pixel, no
    /// cache.
    fn rare_colours_uncached(image: &RgbImage, fraction: f32) -> Vec<bool> {
        let (w, h) = (image.width_px as usize, image.height_px as usize);
        let lut = crate::base::image::srgb_lut();
        let bin = |lab: [f32; 3]| {
            let q = |x: f32, lo: f32, width: f32, n: usize| (((x - lo) / width).floor().max(0.0) as usize).min(n - 1);
            (q(lab[0], 0.0, 5.0, 20) * 32 + q(lab[1], -128.0, 8.0, 32)) * 32 + q(lab[2], -128.0, 8.0, 32)
        };
        let bins: Vec<usize> = (0..w * h)
            .map(|i| {
                let (u, v) = (i % w, i / w);
                let (mut acc, mut n) = ([0u32; 3], 0);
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
        let mut count = vec![0u32; 20 * 32 * 32];
        for &b in &bins {
            count[b] += 1;
        }
        bins.iter().map(|&b| (count[b] as f32) < fraction * (w * h) as f32).collect()
    }

    /// The cached, separable version gives exactly the uncached one's mask, on a noisy frame
    /// with flat regions (cache hits), gradients and colour noise (misses and collisions).
    #[test]
    fn rare_colours_is_exactly_the_uncached_mask() {
        let (w, h) = (157u32, 93u32);
        let mut rng = crate::base::rng::SplitMix64::new(4);
        let mut data = Vec::with_capacity((w * h * 3) as usize);
        for v in 0..h {
            for u in 0..w {
                let base = if (u / 30 + v / 20) % 3 == 0 {
                    [200.0, 180.0, 150.0]
                } else {
                    [40.0 + u as f64, 90.0, v as f64 * 2.0]
                };
                for c in base {
                    data.push((c + rng.normal() * 6.0).clamp(0.0, 255.0) as u8);
                }
            }
        }
        let image = RgbImage::new(w, h, data).expect("image");
        for fraction in [0.001, 0.004, 0.02] {
            let fast = rare_colours(&image, fraction);
            assert_eq!(fast, rare_colours_uncached(&image, fraction), "fraction {fraction}");
            assert!(fast.iter().any(|&r| r) && fast.iter().any(|&r| !r), "fraction {fraction}");
        }
    }
}
