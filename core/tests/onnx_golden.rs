//! The committed Siamese model, run by tract, against the golden outputs (onnxruntime on the same
//! file since its weights are stored as float16; PyTorch's for a float32 export); and the Rust
//! preprocessing against numpy's on the same PNG crops. Both to 1e-4. Where the golden folder keeps
//! the float32-weight model's outputs (`output_f32_weights.f32`), halving the weights must have moved
//! them by at most 2e-3 (measured: 8.3e-4).
//!
//! `GAZEPICK_MODEL=/path/stem.onnx` checks another model (its golden folder is `stem-golden/`).

use std::path::{Path, PathBuf};

use gazepick_core::base::image::RgbImage;
use gazepick_core::matching::embed::{CropView, Embedder};
use gazepick_core::matching::onnx::{crop_tensor, OnnxEmbedder};

fn model_path() -> PathBuf {
    std::env::var_os("GAZEPICK_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/siamese-mobilenetv2.onnx"))
}

fn golden_dir(model: &Path) -> PathBuf {
    let stem = model.with_extension("");
    PathBuf::from(format!("{}-golden", stem.display()))
}

fn read_f32(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
}

fn read_png(path: &Path) -> RgbImage {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).expect("png")));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("png size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    buf.truncate(info.buffer_size());
    RgbImage::new(info.width, info.height, buf).expect("rgb")
}

#[derive(serde::Deserialize)]
struct Golden {
    crops: Vec<String>,
    input_px: u32,
    dim: usize,
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn tract_and_the_rust_preprocessing_match_the_golden_outputs() {
    let model = model_path();
    let dir = golden_dir(&model);
    let golden: Golden =
        serde_json::from_str(&std::fs::read_to_string(dir.join("golden.json")).expect("golden.json")).expect("golden");
    let embedder = OnnxEmbedder::open(&model).expect("model");
    assert_eq!(embedder.card().input_px, golden.input_px);
    assert_eq!(embedder.dim(), golden.dim);
    let input = read_f32(&dir.join("input.f32"));
    let output = read_f32(&dir.join("output.f32"));
    let n = golden.crops.len();
    let s = golden.input_px as usize;
    assert_eq!(input.len(), n * 3 * s * s);

    // numpy's preprocessing = Rust's.
    let images: Vec<RgbImage> = golden.crops.iter().map(|c| read_png(&dir.join(c))).collect();
    let mine: Vec<f32> = images.iter().flat_map(|im| crop_tensor(im, golden.input_px).expect("tensor")).collect();
    let d = max_abs_diff(&mine, &input);
    assert!(d <= 1e-4, "preprocessing differs by {d}");

    // tract on the golden input = the reference runtime.
    let got = embedder.run_tensor(&input, n).expect("run");
    let d = max_abs_diff(&got, &output);
    assert!(d <= 1e-4, "tract differs from the golden outputs by {d}");
    let f32_weights = dir.join("output_f32_weights.f32");
    if f32_weights.exists() {
        let d = max_abs_diff(&got, &read_f32(&f32_weights));
        assert!(d <= 2e-3, "the float16 weights moved the embeddings by {d}");
    }

    // The embedder end to end (batched and one by one) gives the same vectors.
    let views: Vec<CropView<'_>> = images.iter().map(CropView::whole).collect();
    let batched = embedder.embed_all(&views).expect("embed_all");
    for (k, (b, v)) in batched.iter().zip(&views).enumerate() {
        let one = embedder.embed(*v).expect("embed");
        assert!(max_abs_diff(b, &one) <= 1e-5, "crop {k}: batched vs single");
        assert!(
            max_abs_diff(b, &output[k * golden.dim..(k + 1) * golden.dim]) <= 1e-4,
            "crop {k}: vs the golden outputs"
        );
        let norm: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "crop {k}: |e| = {norm}");
    }
}

#[test]
fn a_model_that_disagrees_with_its_card_is_refused() {
    let model = model_path();
    let bytes = std::fs::read(&model).expect("model");
    let card_text = std::fs::read_to_string(model.with_extension("json")).expect("card");
    let mut card = gazepick_core::matching::onnx::ModelCard::from_json(&card_text, "card.json").expect("card");
    card.dim += 1;
    let e = OnnxEmbedder::from_bytes(&bytes, card.clone(), "m.onnx").expect_err("wrong dim");
    assert!(e.to_string().starts_with("m.onnx: output 0:"), "{e}");
    card.dim -= 1;
    card.input_px = 17;
    let e = OnnxEmbedder::from_bytes(&bytes, card.clone(), "m.onnx").expect_err("wrong input size");
    assert!(e.to_string().starts_with("m.onnx: "), "{e}");
    let e = OnnxEmbedder::from_bytes(&bytes[..bytes.len() / 2], card, "m.onnx").expect_err("truncated");
    assert!(e.to_string().starts_with("m.onnx: graph:"), "{e}");
    let missing = OnnxEmbedder::open(Path::new("/nonexistent/model.onnx")).expect_err("missing");
    assert!(missing.to_string().contains("/nonexistent/model.json"), "{missing}");
}
