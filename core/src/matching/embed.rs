//! Crop embeddings (paper §5): a crop in, a vector out, compared by squared Euclidean distance.
//!
//! [`Embedder`] is the seam between the pipeline and whatever computes the vectors: the Siamese
//! network branch (ONNX, run by tract; see the `onnx` side of the project) or [`ColourTexture`],
//! a classical descriptor that needs no training and is the baseline the network must beat.
//!
//! Both sides of a match go through the same embedder: the robot's masked crops (once per robot
//! estimate; [`crate::session`] caches them) and the glasses crops around the gaze point.

use crate::base::image::RgbImage;
use crate::base::image::{lab_from_srgb, srgb_lut};
use crate::{Error, Result};

/// A crop to embed: an image and, for robot crops, which of its pixels belong to the object.
#[derive(Debug, Clone, Copy)]
pub struct CropView<'a> {
    /// The pixels.
    pub image: &'a RgbImage,
    /// `width * height` flags, row-major; `None`: every pixel counts.
    pub mask: Option<&'a [bool]>,
}

impl<'a> CropView<'a> {
    /// A crop where every pixel counts.
    pub fn whole(image: &'a RgbImage) -> Self {
        Self { image, mask: None }
    }
}

/// An embedding vector.
pub type Embedding = Vec<f32>;

/// Squared Euclidean distance (the paper's); `f32::INFINITY` when the lengths differ, NaN when an
/// entry is NaN.
pub fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    if a.len() != b.len() {
        return f32::INFINITY;
    }
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Something that turns crops into vectors comparable by squared Euclidean distance. `Sync`: a
/// live node embeds robot crops on its estimator thread while triggers are answered on another.
pub trait Embedder: Send + Sync {
    /// A short name for reports (`colour-texture`, `siamese-resnet50`).
    fn name(&self) -> &str;
    /// Length of the vectors.
    fn dim(&self) -> usize;
    /// Embed one crop. Errors on a crop with no usable pixel.
    fn embed(&self, crop: CropView<'_>) -> Result<Embedding>;
    /// Embed several crops (a network batches them; the default embeds one by one).
    fn embed_all(&self, crops: &[CropView<'_>]) -> Result<Vec<Embedding>> {
        crops.iter().map(|c| self.embed(*c)).collect()
    }
}

impl<T: Embedder + ?Sized> Embedder for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn embed(&self, crop: CropView<'_>) -> Result<Embedding> {
        (**self).embed(crop)
    }
    fn embed_all(&self, crops: &[CropView<'_>]) -> Result<Vec<Embedding>> {
        (**self).embed_all(crops)
    }
}

/// Options of [`ColourTexture`].
#[derive(Debug, Clone, Copy)]
pub struct ColourTextureOptions {
    /// Bins of CIELAB lightness `L*` over `[0, 100]`.
    pub l_bins: usize,
    /// Bins of each of `a*` and `b*` over `[-chroma_range, chroma_range]`.
    pub ab_bins: usize,
    /// Half range of the `a*` / `b*` axes.
    pub chroma_range: f32,
    /// Share of the colour block in the squared norm (the texture block has the rest).
    pub colour_weight: f32,
    /// Standard deviation of the centre weighting, as a fraction of the crop's larger side
    /// (the object, or the gaze point, is at the centre); `0` weights every pixel equally.
    pub centre_sigma: f32,
}

impl Default for ColourTextureOptions {
    fn default() -> Self {
        Self { l_bins: 4, ab_bins: 6, chroma_range: 48.0, colour_weight: 0.75, centre_sigma: 0.15 }
    }
}

/// The classical baseline: a soft-binned CIELAB colour histogram and a texture histogram
/// (rotation-invariant uniform LBP, 8 neighbours at radius 1, plus a gradient-magnitude histogram)
/// over the crop's object pixels, centre-weighted, each block square-rooted (Hellinger) so the
/// vector has unit length and squared distances lie in `[0, 2]`.
///
/// CIELAB because its distances follow perceived colour difference and it separates lightness
/// (which exposure changes between two cameras) from chroma; rotation-invariant LBP because the
/// glasses see the object rolled and from other sides than the robot.
#[derive(Debug, Clone, Default)]
pub struct ColourTexture {
    /// Options.
    pub options: ColourTextureOptions,
}

const LBP_BINS: usize = 10;
const GRAD_BINS: usize = 6;

/// Linear soft binning of `x` over `n` bins spanning `[lo, hi]`: (lower bin, weight of the upper).
fn soft_bin(x: f32, lo: f32, hi: f32, n: usize) -> (usize, f32) {
    let t = ((x - lo) / (hi - lo) * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
    let i = (t.floor() as usize).min(n.saturating_sub(2));
    (i, (t - i as f32).clamp(0.0, 1.0))
}

impl ColourTexture {
    fn colour_dim(&self) -> usize {
        self.options.l_bins * self.options.ab_bins * self.options.ab_bins
    }
}

impl Embedder for ColourTexture {
    fn name(&self) -> &str {
        "colour-texture"
    }

    fn dim(&self) -> usize {
        self.colour_dim() + LBP_BINS + GRAD_BINS
    }

    fn embed(&self, crop: CropView<'_>) -> Result<Embedding> {
        let o = &self.options;
        let img = crop.image;
        let (w, h) = (img.width_px as usize, img.height_px as usize);
        if o.l_bins < 2
            || o.ab_bins < 2
            || o.chroma_range.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
            || !(0.0..=1.0).contains(&o.colour_weight)
        {
            return Err(Error::BadOption {
                name: "colour_texture",
                value: format!("{o:?}"),
                message: "needs l_bins, ab_bins >= 2, chroma_range > 0, colour_weight in [0, 1]",
            });
        }
        if let Some(m) = crop.mask {
            if m.len() != w * h {
                return Err(Error::ImageData {
                    what: "crop mask",
                    width: img.width_px,
                    height: img.height_px,
                    expected: w * h,
                    got: m.len(),
                });
            }
        }
        let inside = |u: usize, v: usize| crop.mask.is_none_or(|m| m.get(v * w + u).copied().unwrap_or(false));
        let lut = srgb_lut();
        let lab: Vec<[f32; 3]> =
            (0..w * h).map(|i| lab_from_srgb(img.pixel((i % w) as u32, (i / w) as u32), &lut)).collect();
        let sigma = o.centre_sigma * w.max(h) as f32;
        let (cu, cv) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let weight = |u: usize, v: usize| {
            if sigma <= 0.0 {
                return 1.0;
            }
            let (du, dv) = (u as f32 - cu, v as f32 - cv);
            (-(du * du + dv * dv) / (2.0 * sigma * sigma)).exp()
        };
        let (nl, nab) = (o.l_bins, o.ab_bins);
        let mut colour = vec![0f32; self.colour_dim()];
        let mut lbp = [0f32; LBP_BINS];
        let mut grad = [0f32; GRAD_BINS];
        let mut total = 0f32;
        const RING: [(isize, isize); 8] = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];
        for v in 0..h {
            for u in 0..w {
                if !inside(u, v) {
                    continue;
                }
                let wt = weight(u, v);
                total += wt;
                let [l, a, b] = lab[v * w + u];
                let (il, fl) = soft_bin(l, 0.0, 100.0, nl);
                let (ia, fa) = soft_bin(a, -o.chroma_range, o.chroma_range, nab);
                let (ib, fb) = soft_bin(b, -o.chroma_range, o.chroma_range, nab);
                for (dl, wl) in [(0, 1.0 - fl), (1, fl)] {
                    for (da, wa) in [(0, 1.0 - fa), (1, fa)] {
                        for (db, wb) in [(0, 1.0 - fb), (1, fb)] {
                            let k = ((il + dl) * nab + ia + da) * nab + ib + db;
                            if let Some(c) = colour.get_mut(k) {
                                *c += wt * wl * wa * wb;
                            }
                        }
                    }
                }
                // Texture needs the whole 3x3 neighbourhood on the object.
                if u == 0 || v == 0 || u + 1 >= w || v + 1 >= h {
                    continue;
                }
                let ring: Option<Vec<f32>> = RING
                    .iter()
                    .map(|&(du, dv)| {
                        let (x, y) = ((u as isize + du) as usize, (v as isize + dv) as usize);
                        inside(x, y).then(|| lab[y * w + x][0])
                    })
                    .collect();
                let Some(ring) = ring else { continue };
                // Rotation-invariant uniform LBP: the number of brighter neighbours when the
                // pattern has at most two 0/1 transitions, else "non-uniform". A 2-unit margin
                // keeps flat regions' sensor noise from flipping bits.
                let bits: Vec<bool> = ring.iter().map(|&n| n >= l + 2.0).collect();
                let transitions = (0..8).filter(|&i| bits[i] != bits[(i + 1) % 8]).count();
                let code = if transitions <= 2 { bits.iter().filter(|&&b| b).count() } else { 9 };
                lbp[code] += wt;
                let gx = ring[0] - ring[4];
                let gy = ring[2] - ring[6];
                let g = (gx * gx + gy * gy).sqrt();
                // Log-spaced magnitude bins: flat, faint, ..., strong edges (L* units per 2 px).
                let gb = if g < 1.0 { 0 } else { ((g.log2() + 1.0) as usize).min(GRAD_BINS - 1) };
                grad[gb] += wt;
            }
        }
        if total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::EmptyCrop { what: "crop", width: img.width_px, height: img.height_px });
        }
        let mut out = Vec::with_capacity(self.dim());
        let block = |out: &mut Vec<f32>, h: &[f32], share: f32| {
            let s: f32 = h.iter().sum();
            out.extend(h.iter().map(|x| if s > 0.0 { (share * x / s).sqrt() } else { 0.0 }));
        };
        let tw = 1.0 - o.colour_weight;
        block(&mut out, &colour, o.colour_weight);
        // With no textured pixel (a tiny or one-pixel-wide mask) the texture block is zero and
        // the colour block alone is normalised to unit length.
        let textured: f32 = lbp.iter().sum();
        if textured > 0.0 {
            block(&mut out, &lbp, tw * 0.6);
            block(&mut out, &grad, tw * 0.4);
        } else {
            out.iter_mut().for_each(|x| *x /= o.colour_weight.sqrt().max(1e-6));
            out.extend(std::iter::repeat_n(0.0, LBP_BINS + GRAD_BINS));
        }
        Ok(out)
    }
}

/// Several embedders side by side, weighted: the vector is the concatenation of each part's
/// vector scaled by `sqrt(weight)`, so the squared distance is `sum(weight_i * d_i)`, the weighted
/// sum of the parts' distances, and vectors from different fusions never mix (the name says which).
///
/// Each part sees the same crop and honours or ignores its mask as it does alone (the network
/// ignores it; the colour-texture baseline uses it), so a fusion of the two sees glasses crops the
/// way each part was tuned on.
pub struct Fused {
    parts: Vec<(Box<dyn Embedder + Sync>, f32)>,
    name: String,
    dim: usize,
}

impl std::fmt::Debug for Fused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fused").field("name", &self.name).field("dim", &self.dim).finish()
    }
}

impl Fused {
    /// Fuse `parts` (embedder, weight). Weights must be finite, non-negative and not all zero.
    pub fn new(parts: Vec<(Box<dyn Embedder + Sync>, f32)>) -> Result<Self> {
        if parts.is_empty() {
            return Err(Error::BadOption {
                name: "fused parts",
                value: "0".into(),
                message: "needs at least one embedder",
            });
        }
        if let Some((e, w)) = parts.iter().find(|(_, w)| !w.is_finite() || *w < 0.0) {
            return Err(Error::BadOption {
                name: "fused weight",
                value: format!("{w} ({})", e.name()),
                message: "must be finite and >= 0",
            });
        }
        if parts.iter().all(|(_, w)| *w == 0.0) {
            return Err(Error::BadOption {
                name: "fused weight",
                value: "0".into(),
                message: "not all weights may be 0",
            });
        }
        let name = parts.iter().map(|(e, w)| format!("{}*{w}", e.name())).collect::<Vec<_>>().join("+");
        let dim = parts.iter().map(|(e, _)| e.dim()).sum();
        Ok(Self { parts, name, dim })
    }
}

impl Embedder for Fused {
    fn name(&self) -> &str {
        &self.name
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn embed(&self, crop: CropView<'_>) -> Result<Embedding> {
        Ok(self.embed_all(&[crop])?.pop().unwrap_or_default())
    }
    fn embed_all(&self, crops: &[CropView<'_>]) -> Result<Vec<Embedding>> {
        let mut out: Vec<Embedding> = crops.iter().map(|_| Vec::with_capacity(self.dim)).collect();
        for (e, w) in &self.parts {
            let s = w.sqrt();
            for (o, v) in out.iter_mut().zip(e.embed_all(crops)?) {
                o.extend(v.into_iter().map(|x| x * s));
            }
        }
        Ok(out)
    }
}

/// Test-time mirroring (ours): each crop is embedded as it is and mirrored left to right, and the
/// two vectors averaged. The wearer and the robot see an object from different sides, and a label
/// or handle off the object's axis sits on opposite sides of their crops; the mean of the two
/// views depends less on which. Unit-length inner vectors stay unit length (the mean is
/// renormalised), so the inner embedder's distance scale and thresholds still apply.
pub struct Mirrored<E> {
    inner: E,
    name: String,
}

impl<E: Embedder> Mirrored<E> {
    /// Mirror `inner`'s crops.
    pub fn new(inner: E) -> Self {
        let name = format!("{}+mirror", inner.name());
        Self { inner, name }
    }
}

impl<E> std::fmt::Debug for Mirrored<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mirrored").field("name", &self.name).finish()
    }
}

/// `image` (and `mask`) mirrored left to right.
pub fn mirror(image: &RgbImage, mask: Option<&[bool]>) -> (RgbImage, Option<Vec<bool>>) {
    let (w, h) = (image.width_px as usize, image.height_px as usize);
    let mut data = Vec::with_capacity(image.data.len());
    for row in image.data.chunks_exact(3 * w.max(1)).take(h) {
        for px in row.chunks_exact(3).rev() {
            data.extend_from_slice(px);
        }
    }
    let mask = mask.map(|m| m.chunks_exact(w.max(1)).take(h).flat_map(|row| row.iter().rev().copied()).collect());
    (RgbImage { width_px: image.width_px, height_px: image.height_px, data }, mask)
}

impl<E: Embedder> Embedder for Mirrored<E> {
    fn name(&self) -> &str {
        &self.name
    }
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn embed(&self, crop: CropView<'_>) -> Result<Embedding> {
        Ok(self.embed_all(&[crop])?.pop().unwrap_or_default())
    }
    fn embed_all(&self, crops: &[CropView<'_>]) -> Result<Vec<Embedding>> {
        let mirrored: Vec<(RgbImage, Option<Vec<bool>>)> = crops.iter().map(|c| mirror(c.image, c.mask)).collect();
        let mut all: Vec<CropView<'_>> = crops.to_vec();
        all.extend(mirrored.iter().map(|(image, mask)| CropView { image, mask: mask.as_deref() }));
        let vectors = self.inner.embed_all(&all)?;
        let (plain, flipped) = vectors.split_at(crops.len());
        Ok(plain
            .iter()
            .zip(flipped)
            .map(|(a, b)| {
                let norm_in = a.iter().map(|v| v * v).sum::<f32>().sqrt();
                let mean: Vec<f32> = a.iter().zip(b).map(|(x, y)| 0.5 * (x + y)).collect();
                let norm = mean.iter().map(|v| v * v).sum::<f32>().sqrt();
                // Keep the inner vectors' length (unit for the network), so thresholds carry over.
                let s = if norm > 0.0 { norm_in / norm } else { 1.0 };
                mean.into_iter().map(|v| v * s).collect()
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solid(w: u32, h: u32, rgb: [u8; 3]) -> RgbImage {
        RgbImage::new(w, h, (0..w * h).flat_map(|_| rgb).collect()).expect("image")
    }

    fn stripes(w: u32, h: u32, a: [u8; 3], b: [u8; 3], period: u32) -> RgbImage {
        let data = (0..w * h).flat_map(|i| if (i % w / period).is_multiple_of(2) { a } else { b }).collect();
        RgbImage::new(w, h, data).expect("image")
    }

    #[test]
    fn vectors_have_unit_length_and_distances_order_colours() {
        let e = ColourTexture::default();
        let red = e.embed(CropView::whole(&solid(40, 30, [200, 30, 30]))).expect("red");
        let red2 = e.embed(CropView::whole(&solid(64, 64, [190, 35, 30]))).expect("red2");
        let blue = e.embed(CropView::whole(&solid(40, 30, [30, 40, 200]))).expect("blue");
        assert_eq!(red.len(), e.dim());
        let norm: f32 = red.iter().map(|x| x * x).sum();
        assert!((norm - 1.0).abs() < 1e-4, "norm {norm}");
        let (near, far) = (squared_distance(&red, &red2), squared_distance(&red, &blue));
        assert!(near < 0.1 && far > 1.0, "near {near} far {far}");
        assert!(far <= 2.0 + 1e-4);
    }

    #[test]
    fn texture_separates_equal_colour_histograms() {
        let e = ColourTexture::default();
        let (a, b) = ([220, 220, 220], [40, 40, 40]);
        let fine = e.embed(CropView::whole(&stripes(64, 64, a, b, 1))).expect("fine");
        let coarse = e.embed(CropView::whole(&stripes(64, 64, a, b, 8))).expect("coarse");
        let coarse2 = e.embed(CropView::whole(&stripes(48, 64, a, b, 8))).expect("coarse2");
        assert!(squared_distance(&coarse, &coarse2) < 0.5 * squared_distance(&fine, &coarse));
    }

    #[test]
    fn the_mask_decides_which_pixels_count() {
        let e = ColourTexture::default();
        // Left half red, right half blue; masking the right half away leaves red.
        let img = stripes(40, 40, [200, 30, 30], [30, 40, 200], 20);
        let mask: Vec<bool> = (0..1600).map(|i| i % 40 < 20).collect();
        let masked = e.embed(CropView { image: &img, mask: Some(&mask) }).expect("masked");
        let red = e.embed(CropView::whole(&solid(20, 40, [200, 30, 30]))).expect("red");
        assert!(squared_distance(&masked, &red) < 0.05);
        let none = vec![false; 1600];
        assert!(matches!(e.embed(CropView { image: &img, mask: Some(&none) }), Err(Error::EmptyCrop { .. })));
        assert!(matches!(e.embed(CropView { image: &img, mask: Some(&none[..10]) }), Err(Error::ImageData { .. })));
        let empty = RgbImage::new(0, 0, Vec::new()).expect("empty");
        assert!(matches!(e.embed(CropView::whole(&empty)), Err(Error::EmptyCrop { .. })));
    }

    /// A left-right asymmetric embedder: the share of red in the left and in the right half of
    /// the masked pixels, unit length.
    struct Halves;
    impl Embedder for Halves {
        fn name(&self) -> &str {
            "halves"
        }
        fn dim(&self) -> usize {
            2
        }
        fn embed(&self, crop: CropView<'_>) -> Result<Embedding> {
            let w = crop.image.width_px as usize;
            let mut v = [0.0f32; 2];
            for (i, px) in crop.image.data.chunks_exact(3).enumerate() {
                if crop.mask.is_none_or(|m| m[i]) {
                    v[usize::from(i % w >= w / 2)] += f32::from(px[0]);
                }
            }
            let n = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-6);
            Ok(vec![v[0] / n, v[1] / n])
        }
    }

    #[test]
    fn mirroring_averages_a_crop_and_its_mirror_image() {
        // Red on the left, black on the right; the mask drops the image's first column.
        let img = stripes(8, 2, [200, 0, 0], [0, 0, 0], 4);
        let mask: Vec<bool> = (0..16).map(|i| i % 8 != 0).collect();
        let (flipped, flipped_mask) = mirror(&img, Some(&mask));
        assert_eq!(&flipped.data[..3], &[0, 0, 0]);
        assert_eq!(&flipped.data[21..24], &[200, 0, 0]);
        assert_eq!(flipped_mask.as_deref().map(|m| (m[0], m[7], m[8], m[15])), Some((true, false, true, false)));
        let (back, back_mask) = mirror(&flipped, flipped_mask.as_deref());
        assert_eq!((back, back_mask), (img.clone(), Some(mask.clone())));

        let plain = Halves.embed(CropView::whole(&img)).expect("plain");
        assert!(plain[0] > 0.99 && plain[1] < 0.01, "{plain:?}");
        let m = Mirrored::new(Halves);
        assert_eq!((m.name(), m.dim()), ("halves+mirror", 2));
        let a = m.embed(CropView::whole(&img)).expect("mirrored");
        let b = m.embed(CropView::whole(&flipped)).expect("mirrored of the mirror image");
        // Both halves count alike, and the vector keeps unit length.
        assert!((a[0] - a[1]).abs() < 1e-6 && (a[0] * a[0] + a[1] * a[1] - 1.0).abs() < 1e-5, "{a:?}");
        assert!(squared_distance(&a, &b) < 1e-10);
        // A masked crop goes through the batch path alike.
        let masked = m.embed_all(&[CropView { image: &img, mask: Some(&mask) }]).expect("masked");
        assert!((masked[0][0] - masked[0][1]).abs() < 1e-6);
        let boxed: Box<dyn Embedder + Sync> = Box::new(Halves);
        assert_eq!(Mirrored::new(boxed).embed(CropView::whole(&img)).expect("boxed"), a);
    }

    #[test]
    fn a_fusion_sums_the_weighted_distances_of_its_parts() {
        let (a, b) = (solid(40, 30, [200, 30, 30]), stripes(40, 30, [200, 30, 30], [30, 40, 200], 4));
        let ct = ColourTexture::default();
        let d =
            squared_distance(&ct.embed(CropView::whole(&a)).expect("a"), &ct.embed(CropView::whole(&b)).expect("b"));
        let narrow = ColourTexture { options: ColourTextureOptions { centre_sigma: 0.0, ..Default::default() } };
        let dn = squared_distance(
            &narrow.embed(CropView::whole(&a)).expect("a"),
            &narrow.embed(CropView::whole(&b)).expect("b"),
        );
        let f = Fused::new(vec![(Box::new(ct), 0.3), (Box::new(narrow), 2.0)]).expect("fused");
        let v = f.embed_all(&[CropView::whole(&a), CropView::whole(&b)]).expect("embed");
        assert_eq!(v[0].len(), f.dim());
        let df = squared_distance(&v[0], &v[1]);
        assert!((df - (0.3 * d + 2.0 * dn)).abs() < 1e-4 * (1.0 + df), "{df} vs {d} {dn}");
        assert!(d > 0.05, "the parts must see a difference: {d}");
        assert!(f.name().contains("colour-texture*0.3"), "{}", f.name());
        assert!(Fused::new(vec![(Box::new(ColourTexture::default()), f32::NAN)]).is_err());
        assert!(Fused::new(vec![(Box::new(ColourTexture::default()), 0.0)]).is_err());
        assert!(Fused::new(Vec::new()).is_err());
    }

    #[test]
    fn lab_of_known_colours() {
        let lut = srgb_lut();
        let white = lab_from_srgb([255, 255, 255], &lut);
        assert!((white[0] - 100.0).abs() < 0.1 && white[1].abs() < 0.1 && white[2].abs() < 0.1, "{white:?}");
        let red = lab_from_srgb([255, 0, 0], &lut);
        // CIELAB of sRGB red: (53.24, 80.09, 67.20).
        assert!(
            (red[0] - 53.24).abs() < 0.1 && (red[1] - 80.09).abs() < 0.2 && (red[2] - 67.20).abs() < 0.2,
            "{red:?}"
        );
    }
}
