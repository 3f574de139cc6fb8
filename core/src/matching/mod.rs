//! The matching layer: crops to embeddings to the nearest object (may import `base`).
//!
//! | module | holds |
//! | --- | --- |
//! | [`embed`] | crop embeddings behind a trait: a classical colour/texture baseline, fusion, mirroring |
//! | [`onnx`] | the Siamese network (ONNX, run by tract) behind the same trait (feature `onnx`) |
//! | [`choice`] | an embedder by name (`onnx`, `colour-texture`, `fused`) with its unsure distance and mask rule |
//! | [`identify`] | nearest robot crop, margin confidence, "unsure", multi-crop fusion |
//! | [`confidence`] | the calibrated probability that an answer is right (logistic, fitted on tuning seeds), pick or ask, calibration error, risk-coverage |

#[cfg(feature = "onnx")]
pub mod choice;
pub mod confidence;
pub mod embed;
pub mod identify;
#[cfg(feature = "onnx")]
pub mod onnx;
