//! Time the Siamese model under tract on this thread, every figure against the first in the same
//! process: a symbolic batch against fixed ones, and fixed batches of 1, 2 and 4 per crop.
//! `RAYON_NUM_THREADS=1 cargo run --release -p gazepick-core --features native,onnx --example onnx_speed [MODEL.onnx]`
use std::time::Instant;
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let path = std::env::args().nth(1).unwrap_or("models/siamese-mobilenetv2.onnx".into());
    let s = 128usize;
    let runs = 24usize;
    let mut baseline: Option<f64> = None;
    // `None`: a symbolic batch, run one crop at a time.
    for batch in [Some(1usize), None, Some(2), Some(4)] {
        let mut m = tract_onnx::onnx().model_for_path(&path)?;
        let n = batch.unwrap_or(1);
        let dim = match batch {
            Some(b) => b.to_dim(),
            None => m.symbols.sym("N").to_dim(),
        };
        m = m.with_input_fact(0, f32::fact([dim, 3.to_dim(), s.to_dim(), s.to_dim()]).into())?;
        let plan = m.into_optimized()?.into_runnable()?;
        let input = Tensor::from_shape(&[n, 3, s, s], &vec![0.5f32; n * 3 * s * s])?;
        for _ in 0..3 {
            plan.run(tvec!(input.clone().into()))?;
        }
        let t0 = Instant::now();
        for _ in 0..runs / n {
            plan.run(tvec!(input.clone().into()))?;
        }
        let per_crop = t0.elapsed().as_secs_f64() * 1e3 / (runs / n * n) as f64;
        let base = *baseline.get_or_insert(per_crop);
        let name = batch.map_or("symbolic batch, 1 crop a run".to_string(), |b| format!("fixed batch of {b}"));
        println!("{name:<30} {per_crop:7.2} ms per crop  ({:.2} x the fixed batch of 1)", per_crop / base);
    }
    Ok(())
}
