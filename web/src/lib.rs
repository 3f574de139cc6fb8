//! gazepick browser glue: wasm-bindgen bindings over `gazepick-core`.
//!
//! Glue only: every computation lives in the core. `WebDemo` is the browser demo (`www/`): a
//! dropped MCAP log goes through the same pipeline as `gazepick run`, and the visitor's pointer
//! on the wearer's view is the gaze. `WebEmbedder` is the Siamese network alone;
//! `web/tests/node_embedder.mjs` runs it under node against the golden outputs of the committed
//! model and times it. Both are in `bindings`, compiled for wasm32 only; natively (the tests) the
//! crate is [`demo::Demo`] and the page's types.
#![deny(missing_docs)]

pub mod demo;
pub mod generated;
pub mod page;
pub mod recording;

// wasm-bindgen's exports: compiled for the browser only (web/Cargo.toml says why).
#[cfg(target_arch = "wasm32")]
mod bindings;
#[cfg(target_arch = "wasm32")]
pub use bindings::*;

pub use gazepick_core::VERSION;
