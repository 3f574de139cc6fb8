//! The Siamese network branch (paper §5) as an ONNX model, run by tract, natively and in wasm32.
//!
//! A model is two files: the ONNX graph (`training/` exports it) and its *card*, a JSON file with
//! the same stem that says what the graph expects ([`ModelCard`]). The graph takes a batch of crops
//! `[N, 3, S, S]` (symbolic `N`; the embedder runs it at `N` = 1 and 4), RGB in `[0, 1]` (ImageNet normalisation is inside the graph), and returns unit
//! length embeddings `[N, D]`; squared distances therefore lie in `[0, 4]`.
//!
//! Crops become tensors by [`crop_tensor`]: letterboxed onto a black square, then area-resampled
//! to `S x S`. `training/gazepick_train/preprocess.py` is the same function in numpy; the golden
//! test checks both agree. The embedder uses the pixels as given and ignores [`CropView::mask`]:
//! masked robot crops are already black outside their mask, and glasses crops are seen whole, as
//! in training.

use std::sync::Arc;

use serde::Deserialize;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use crate::base::image::RgbImage;
use crate::matching::embed::{CropView, Embedder, Embedding};
use crate::{Error, Result};

/// The card format this reader understands.
pub const CARD_FORMAT: &str = "gazepick-siamese/1";

/// What a model file is, read from its card (`<stem>.json` beside `<stem>.onnx`).
#[derive(Debug, Clone, Deserialize)]
pub struct ModelCard {
    /// Always [`CARD_FORMAT`].
    pub format: String,
    /// Name for reports (`siamese-mobilenetv2`).
    pub name: String,
    /// Side of the square input, px.
    pub input_px: u32,
    /// Embedding length.
    pub dim: usize,
    /// Squared-distance threshold at the best validation F1 (paper Table 3's threshold): pairs
    /// farther apart than this are "different objects".
    pub threshold: f32,
    /// Preprocessing; only `letterbox-area` exists.
    pub preprocess: String,
    /// Anything else the card says (training data, metrics), kept for reports.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl ModelCard {
    /// Parse and check a card; `file` names it in errors.
    pub fn from_json(text: &str, file: &str) -> Result<Self> {
        let bad = |field: &str, message: String| Error::Model { file: file.into(), field: field.into(), message };
        let card: ModelCard = serde_json::from_str(text).map_err(|e| bad("card", e.to_string()))?;
        if card.format != CARD_FORMAT {
            return Err(bad("format", format!("{:?}, expected {CARD_FORMAT:?}", card.format)));
        }
        if !(16..=1024).contains(&card.input_px) {
            return Err(bad("input_px", format!("{} must be in [16, 1024]", card.input_px)));
        }
        if !(1..=8192).contains(&card.dim) {
            return Err(bad("dim", format!("{} must be in [1, 8192]", card.dim)));
        }
        if !(card.threshold.is_finite() && card.threshold > 0.0) {
            return Err(bad("threshold", format!("{} must be a positive distance", card.threshold)));
        }
        if card.preprocess != "letterbox-area" {
            return Err(bad("preprocess", format!("{:?}: only \"letterbox-area\" is known", card.preprocess)));
        }
        Ok(card)
    }
}

/// Area-resampling weights from `n_in` source pixels onto `n_out`: for each output pixel, the
/// first source pixel and the weights of the source pixels it covers (they sum to 1).
fn area_weights(n_in: usize, n_out: usize) -> Vec<(usize, Vec<f32>)> {
    let scale = n_in as f64 / n_out as f64;
    (0..n_out)
        .map(|i| {
            let (a, b) = (i as f64 * scale, (i + 1) as f64 * scale);
            let first = a.floor() as usize;
            let last = (b.ceil() as usize).min(n_in).max(first + 1);
            let w = (first..last)
                .map(|j| (((j + 1) as f64).min(b) - (j as f64).max(a)).max(0.0) / scale)
                .collect::<Vec<_>>();
            (first, w.into_iter().map(|x| x as f32).collect())
        })
        .collect()
}

/// A crop as the network's input: letterboxed onto a black square of side `max(w, h)` (centred,
/// offsets rounded down), area-resampled to `side x side`, channels first, RGB in `[0, 1]`.
/// Errors on an empty image.
pub fn crop_tensor(image: &RgbImage, side: u32) -> Result<Vec<f32>> {
    let (w, h) = (image.width_px as usize, image.height_px as usize);
    if w == 0 || h == 0 || image.data.len() != w * h * 3 {
        return Err(Error::EmptyCrop { what: "network crop", width: image.width_px, height: image.height_px });
    }
    let s = side as usize;
    let l = w.max(h);
    let (ox, oy) = ((l - w) / 2, (l - h) / 2);
    let weights = area_weights(l, s);
    // Horizontal pass over the image rows: rows[r][x][c].
    let mut rows = vec![0f32; h * s * 3];
    for r in 0..h {
        let src = &image.data[r * w * 3..(r + 1) * w * 3];
        for (x, (first, ws)) in weights.iter().enumerate() {
            let mut acc = [0f32; 3];
            for (k, &wk) in ws.iter().enumerate() {
                let j = first + k;
                if j < ox || j >= ox + w {
                    continue;
                }
                let p = &src[(j - ox) * 3..(j - ox) * 3 + 3];
                for c in 0..3 {
                    acc[c] += wk * f32::from(p[c]);
                }
            }
            rows[(r * s + x) * 3..(r * s + x) * 3 + 3].copy_from_slice(&acc);
        }
    }
    // Vertical pass into CHW.
    let mut out = vec![0f32; 3 * s * s];
    for (y, (first, ws)) in weights.iter().enumerate() {
        for (k, &wk) in ws.iter().enumerate() {
            let j = first + k;
            if j < oy || j >= oy + h {
                continue;
            }
            let row = &rows[(j - oy) * s * 3..(j - oy + 1) * s * 3];
            for x in 0..s {
                for c in 0..3 {
                    out[(c * s + y) * s + x] += wk * row[x * 3 + c];
                }
            }
        }
    }
    for v in &mut out {
        *v /= 255.0;
    }
    Ok(out)
}

/// The Siamese branch behind [`Embedder`].
#[derive(Debug, Clone)]
pub struct OnnxEmbedder {
    card: ModelCard,
    file: String,
    /// The graph for one crop. (A batch of 4 ran 2.45 x slower per crop on one core than one
    /// crop at a time, `core/examples/onnx_speed.rs`: crops run one by one.)
    one: Arc<TypedRunnableModel>,
}

impl OnnxEmbedder {
    /// Load a model from its bytes and card; `file` names the ONNX file in errors. Errors when the
    /// graph does not parse or its input and output shapes disagree with the card.
    pub fn from_bytes(onnx: &[u8], card: ModelCard, file: &str) -> Result<Self> {
        let bad = |field: &str, message: String| Error::Model { file: file.into(), field: field.into(), message };
        let s = card.input_px as usize;
        let model = tract_onnx::onnx().model_for_read(&mut &onnx[..]).map_err(|e| bad("graph", format!("{e:#}")))?;
        if model.inputs.len() != 1 || model.outputs.len() != 1 {
            return Err(bad(
                "graph",
                format!("{} inputs, {} outputs; expected 1 and 1", model.inputs.len(), model.outputs.len()),
            ));
        }
        // The file's own input shape, where it states one, must be the card's.
        let declared = model.input_fact(0).map_err(|e| bad("input 0", format!("{e:#}")))?;
        let dims: Vec<Option<i64>> = declared.shape.dims().map(|d| d.concretize().and_then(|t| t.as_i64())).collect();
        if dims.len() != 4
            || dims[1..].iter().zip([3, s as i64, s as i64]).any(|(d, want)| d.is_some_and(|d| d != want))
        {
            return Err(bad("input 0", format!("shape {dims:?} in the file; the card says [N, 3, {s}, {s}]")));
        }
        // Plans with a concrete batch: tract runs a fixed-shape graph ~6x faster than one with a
        // symbolic batch (10.6 vs 65 ms a crop here, core/examples/onnx_speed.rs).
        let plan = |n: usize| -> Result<Arc<TypedRunnableModel>> {
            let fact = f32::fact([n.to_dim(), 3.to_dim(), s.to_dim(), s.to_dim()]);
            let m = model.clone().with_input_fact(0, fact.into()).map_err(|e| bad("input 0", format!("{e:#}")))?;
            let typed = m.into_typed().map_err(|e| bad("input 0", format!("shape [{n}, 3, {s}, {s}]: {e:#}")))?;
            let out = typed.output_fact(0).map_err(|e| bad("output 0", format!("{e:#}")))?;
            let dims = out.shape.dims();
            let dim_ok = dims.len() == 2 && dims[1].as_i64() == Some(card.dim as i64);
            if !dim_ok || out.datum_type != f32::datum_type() {
                return Err(bad(
                    "output 0",
                    format!("{:?} {:?}; the card says [N, {}] f32", out.datum_type, out.shape, card.dim),
                ));
            }
            typed
                .into_optimized()
                .and_then(|m| m.into_runnable())
                .map_err(|e| bad("graph", format!("optimising: {e:#}")))
        };
        let one = plan(1)?;
        Ok(Self { card, file: file.into(), one })
    }

    /// Load `<stem>.onnx` and its card `<stem>.json`.
    #[cfg(feature = "native")]
    pub fn open(path: &std::path::Path) -> Result<Self> {
        /// A MobileNet-sized model is 9 MB; a ResNet-50 branch about 100 MB.
        const MAX_MODEL_BYTES: u64 = 1 << 30;
        let card_path = path.with_extension("json");
        use crate::base::file::{read_capped, read_text_capped, MAX_TEXT_BYTES};
        let card_text = read_text_capped(&card_path, MAX_TEXT_BYTES, "model card")?;
        let card = ModelCard::from_json(&card_text, &card_path.display().to_string())?;
        let bytes = read_capped(path, MAX_MODEL_BYTES, "ONNX model")?;
        Self::from_bytes(&bytes, card, &path.display().to_string())
    }

    /// The model's card.
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// Run the graph on prepared inputs (`n` crops of [`crop_tensor`]), `n * dim` values out:
    /// one crop a run.
    pub fn run_tensor(&self, input: &[f32], n: usize) -> Result<Vec<f32>> {
        let s = self.card.input_px as usize;
        let per = 3 * s * s;
        let bad = |message: String| Error::Model { file: self.file.clone(), field: "run".into(), message };
        if input.len() != n * per {
            return Err(bad(format!("{} input values for {n} crops of 3 x {s} x {s}", input.len())));
        }
        let mut values = Vec::with_capacity(n * self.card.dim);
        for crop in input.chunks(per) {
            let t = Tensor::from_shape(&[1, 3, s, s], crop).map_err(|e| bad(format!("{e:#}")))?;
            let out = self.one.run(tvec!(t.into())).map_err(|e| bad(format!("{e:#}")))?;
            let view = out[0].to_plain_array_view::<f32>().map_err(|e| bad(format!("{e:#}")))?;
            if view.shape() != [1, self.card.dim] {
                return Err(bad(format!("output shape {:?}, expected [1, {}]", view.shape(), self.card.dim)));
            }
            values.extend(view.iter().copied());
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!(
                "output value {} of crop {} is {}",
                i % self.card.dim,
                i / self.card.dim,
                values[i]
            )));
        }
        Ok(values)
    }
}

impl Embedder for OnnxEmbedder {
    fn name(&self) -> &str {
        &self.card.name
    }

    fn dim(&self) -> usize {
        self.card.dim
    }

    fn embed(&self, crop: CropView<'_>) -> Result<Embedding> {
        let input = crop_tensor(crop.image, self.card.input_px)?;
        self.run_tensor(&input, 1)
    }

    fn embed_all(&self, crops: &[CropView<'_>]) -> Result<Vec<Embedding>> {
        let mut out = Vec::with_capacity(crops.len());
        for c in crops {
            let input = crop_tensor(c.image, self.card.input_px)?;
            out.push(self.run_tensor(&input, 1)?);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_weights_sum_to_one_and_cover_the_source() {
        for (n_in, n_out) in [(10, 4), (4, 10), (192, 128), (7, 7), (1, 5)] {
            let w = area_weights(n_in, n_out);
            let mut cover = vec![0f64; n_in];
            for (first, ws) in &w {
                let sum: f32 = ws.iter().sum();
                assert!((sum - 1.0).abs() < 1e-5, "{n_in}->{n_out}: {sum}");
                for (k, x) in ws.iter().enumerate() {
                    cover[first + k] += f64::from(*x) * n_in as f64 / n_out as f64;
                }
            }
            assert!(cover.iter().all(|c| (c - 1.0).abs() < 1e-4), "{n_in}->{n_out}: {cover:?}");
        }
    }

    #[test]
    fn crop_tensor_letterboxes_and_keeps_the_mean() {
        // A 4 x 2 white image on a 4 x 4 square: rows 1..3 white, the rest black.
        let img = RgbImage::new(4, 2, vec![255; 24]).expect("image");
        let t = crop_tensor(&img, 2).expect("tensor");
        assert_eq!(t.len(), 12);
        for c in 0..3 {
            assert_eq!(&t[c * 4..c * 4 + 4], &[0.5, 0.5, 0.5, 0.5]);
        }
        let empty = RgbImage::new(0, 3, vec![]).expect("image");
        assert!(matches!(crop_tensor(&empty, 8), Err(Error::EmptyCrop { .. })));
    }

    #[test]
    fn cards_are_checked() {
        let ok = r#"{"format":"gazepick-siamese/1","name":"m","input_px":128,"dim":64,"threshold":0.8,"preprocess":"letterbox-area","seed":1}"#;
        let card = ModelCard::from_json(ok, "m.json").expect("card");
        assert_eq!(card.extra.get("seed"), Some(&serde_json::json!(1)));
        for (from, to, field) in [
            ("gazepick-siamese/1", "other/2", "format"),
            ("\"input_px\":128", "\"input_px\":4", "input_px"),
            ("\"threshold\":0.8", "\"threshold\":-1", "threshold"),
            ("letterbox-area", "stretch", "preprocess"),
            ("\"dim\":64", "\"dim\":\"x\"", "card"),
        ] {
            let e = ModelCard::from_json(&ok.replace(from, to), "m.json").expect_err(field).to_string();
            assert!(e.starts_with(&format!("m.json: {field}:")), "{e}");
        }
    }

    #[test]
    fn garbage_is_not_a_model() {
        let card = ModelCard::from_json(
            r#"{"format":"gazepick-siamese/1","name":"m","input_px":32,"dim":8,"threshold":1,"preprocess":"letterbox-area"}"#,
            "m.json",
        )
        .expect("card");
        let e = OnnxEmbedder::from_bytes(b"not a protobuf", card, "m.onnx").expect_err("garbage");
        assert!(e.to_string().starts_with("m.onnx: graph:"), "{e}");
    }
}
