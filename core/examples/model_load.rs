//! Time loading the Siamese model (parse, type, optimise: what the page waits for) and one
//! crop's embedding, for each model given, every figure against the first model's in the same
//! process. Used to compare a model with float32 weights against its float16-weight copy.
//! `RAYON_NUM_THREADS=1 cargo run --release -p gazepick-core --features native,onnx --example model_load -- A.onnx [B.onnx ...]`
use std::time::Instant;

use gazepick_core::matching::onnx::{ModelCard, OnnxEmbedder};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        return Err("usage: model_load A.onnx [B.onnx ...]".into());
    }
    let mut baseline: Option<(f64, f64)> = None;
    for path in &paths {
        let bytes = std::fs::read(path)?;
        let card_path = std::path::Path::new(path).with_extension("json");
        let card = ModelCard::from_json(&std::fs::read_to_string(&card_path)?, &card_path.display().to_string())?;
        let mut load_ms = f64::INFINITY;
        let mut embedder = None;
        for _ in 0..3 {
            let t0 = Instant::now();
            embedder = Some(OnnxEmbedder::from_bytes(&bytes, card.clone(), path)?);
            load_ms = load_ms.min(t0.elapsed().as_secs_f64() * 1e3);
        }
        let embedder = embedder.expect("loaded");
        let s = card.input_px as usize;
        let input = vec![0.5f32; 3 * s * s];
        for _ in 0..3 {
            embedder.run_tensor(&input, 1)?;
        }
        let runs = 24;
        let t0 = Instant::now();
        for _ in 0..runs {
            embedder.run_tensor(&input, 1)?;
        }
        let crop_ms = t0.elapsed().as_secs_f64() * 1e3 / runs as f64;
        let (base_load, base_crop) = *baseline.get_or_insert((load_ms, crop_ms));
        println!(
            "{path}: {} bytes; load {load_ms:.0} ms ({:.2} x), one crop {crop_ms:.2} ms ({:.2} x)",
            bytes.len(),
            load_ms / base_load,
            crop_ms / base_crop
        );
    }
    Ok(())
}
