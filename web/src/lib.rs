//! gazepick browser glue.
//!
//! Placeholder that fixes the workspace layout of `DESIGN.md`: wasm-bindgen bindings over
//! `gazepick-core` arrive with the browser-demo issue. It stays glue only.
#![deny(missing_docs)]

pub use gazepick_core::VERSION;
