//! gazepick browser glue: wasm-bindgen bindings over `gazepick-core`.
//!
//! Glue only: every computation lives in the core. For now it carries the Siamese embedder (the
//! browser demo of the next issue builds on it); `web/tests/node_embedder.mjs` runs it under
//! node against the golden outputs of the committed model and times it.
#![deny(missing_docs)]

use gazepick_core::embed::{CropView, Embedder};
use gazepick_core::onnx::{ModelCard, OnnxEmbedder};
use gazepick_core::project::RgbImage;
use wasm_bindgen::prelude::*;

pub use gazepick_core::VERSION;

fn js_err(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// The Siamese network branch, run by tract in wasm32.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WebEmbedder {
    inner: OnnxEmbedder,
}

#[wasm_bindgen]
impl WebEmbedder {
    /// Load a model from its ONNX bytes and its card (JSON text).
    #[wasm_bindgen(constructor)]
    pub fn new(onnx: &[u8], card_json: &str) -> Result<WebEmbedder, JsError> {
        let card = ModelCard::from_json(card_json, "model card").map_err(js_err)?;
        Ok(Self { inner: OnnxEmbedder::from_bytes(onnx, card, "model").map_err(js_err)? })
    }

    /// Embedding length.
    pub fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// Side of the network input, px.
    #[wasm_bindgen(js_name = inputPx)]
    pub fn input_px(&self) -> u32 {
        self.inner.card().input_px
    }

    /// The card's threshold (squared distance).
    pub fn threshold(&self) -> f32 {
        self.inner.card().threshold
    }

    /// Embed an RGB crop (`width * height * 3` bytes, row-major).
    #[wasm_bindgen(js_name = embedRgb)]
    pub fn embed_rgb(&self, width: u32, height: u32, rgb: Vec<u8>) -> Result<Vec<f32>, JsError> {
        let image = RgbImage::new(width, height, rgb).map_err(js_err)?;
        self.inner.embed(CropView::whole(&image)).map_err(js_err)
    }

    /// Embed a PNG crop.
    #[wasm_bindgen(js_name = embedPng)]
    pub fn embed_png(&self, png: &[u8]) -> Result<Vec<f32>, JsError> {
        let (w, h, rgb) = gazepick_core::log::rgb_from_compressed(png, "png").map_err(js_err)?;
        self.embed_rgb(w, h, rgb)
    }

    /// Run the graph on prepared inputs (`n x 3 x S x S`, as `crop_tensor` makes them).
    #[wasm_bindgen(js_name = runTensor)]
    pub fn run_tensor(&self, input: &[f32], n: usize) -> Result<Vec<f32>, JsError> {
        self.inner.run_tensor(input, n).map_err(js_err)
    }
}
