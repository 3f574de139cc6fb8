//! Time the Siamese model under tract on this thread: symbolic batch vs a fixed batch of 1.
//! `cargo run --release -p gazepick-core --features native,onnx --example onnx_speed [MODEL.onnx]`
use std::time::Instant;
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let path = std::env::args().nth(1).unwrap_or("models/siamese-mobilenetv2.onnx".into());
    let s = 128usize;
    let input = Tensor::from_shape(&[1, 3, s, s], &vec![0.5f32; 3 * s * s])?;
    for fixed in [false, true] {
        let mut m = tract_onnx::onnx().model_for_path(&path)?;
        let n = if fixed { 1.to_dim() } else { m.symbols.sym("N").to_dim() };
        m = m.with_input_fact(0, f32::fact([n, 3.to_dim(), s.to_dim(), s.to_dim()]).into())?;
        let plan = m.into_optimized()?.into_runnable()?;
        for _ in 0..3 {
            plan.run(tvec!(input.clone().into()))?;
        }
        let t0 = Instant::now();
        for _ in 0..20 {
            plan.run(tvec!(input.clone().into()))?;
        }
        println!("fixed batch {fixed}: {:.2} ms per crop", t0.elapsed().as_secs_f64() * 1e3 / 20.0);
    }
    Ok(())
}
