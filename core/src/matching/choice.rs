//! Which embedder matches crops, by name, with the rules that go with each: the default "unsure"
//! distance and whether glasses crops get the table colour model's mask. The CLI's `--embedder`,
//! the evaluation and the browser page all choose through here, so a name means the same
//! matching everywhere.

use serde::Serialize;

use crate::matching::embed::{ColourTexture, Embedder, Fused, Mirrored};
use crate::matching::identify::IdentifyOptions;
use crate::matching::onnx::OnnxEmbedder;
use crate::{Error, Result};

/// An embedder by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum EmbedderKind {
    /// The Siamese network (the committed model, or another ONNX model with its card).
    #[serde(rename = "onnx")]
    Network,
    /// The classical colour-texture baseline (no training).
    #[serde(rename = "colour-texture")]
    ColourTexture,
    /// Both: the network's distance plus a weight times the baseline's.
    #[serde(rename = "fused")]
    Fused,
}

impl EmbedderKind {
    /// Every kind, in the order names are listed.
    pub const ALL: [Self; 3] = [Self::Network, Self::ColourTexture, Self::Fused];

    /// From a name: `onnx` (also `siamese`, `network`), `colour-texture` (also `color-texture`,
    /// `baseline`) or `fused`.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "onnx" | "siamese" | "network" => Ok(Self::Network),
            "colour-texture" | "color-texture" | "baseline" => Ok(Self::ColourTexture),
            "fused" => Ok(Self::Fused),
            other => Err(Error::BadOption {
                name: "embedder",
                value: other.to_string(),
                message: "known: onnx, colour-texture, fused",
            }),
        }
    }

    /// The canonical name (what [`EmbedderKind::parse`] reads and JSON carries).
    pub fn name(self) -> &'static str {
        match self {
            Self::Network => "onnx",
            Self::ColourTexture => "colour-texture",
            Self::Fused => "fused",
        }
    }

    /// Whether the kind needs the network.
    pub fn needs_network(self) -> bool {
        self != Self::ColourTexture
    }

    /// Whether glasses crops get the table colour model's mask: the network was trained on whole
    /// crops and sees them whole; the baseline (alone or fused) compares object colours only.
    pub fn glasses_background(self) -> bool {
        self != Self::Network
    }

    /// The default unsure distance: the network card's best-F1 threshold, the baseline's default,
    /// or for `fused` the threshold plus `fuse_weight` times the baseline's default.
    pub fn max_distance(self, network: Option<&OnnxEmbedder>, fuse_weight: f32) -> Result<f32> {
        let baseline = IdentifyOptions::default().max_distance;
        Ok(match self {
            Self::ColourTexture => baseline,
            Self::Network => self.network_threshold(network)?,
            Self::Fused => self.network_threshold(network)? + fuse_weight * baseline,
        })
    }

    fn network_threshold(self, network: Option<&OnnxEmbedder>) -> Result<f32> {
        network.map(|n| n.card().threshold).ok_or_else(|| self.no_network())
    }

    fn no_network(self) -> Error {
        Error::BadOption {
            name: "embedder",
            value: self.name().to_string(),
            message: "needs the network (an ONNX model with its card); none is loaded",
        }
    }
}

impl std::fmt::Display for EmbedderKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A chosen embedder with what goes with it.
pub struct ChosenEmbedder {
    /// Its kind.
    pub kind: EmbedderKind,
    /// The embedder.
    pub embedder: Box<dyn Embedder + Sync>,
    /// Its default unsure distance ([`EmbedderKind::max_distance`]).
    pub max_distance: f32,
    /// Whether glasses crops get the table colour model's mask ([`EmbedderKind::glasses_background`]).
    pub glasses_background: bool,
}

impl std::fmt::Debug for ChosenEmbedder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChosenEmbedder")
            .field("kind", &self.kind)
            .field("name", &self.embedder.name())
            .field("max_distance", &self.max_distance)
            .finish()
    }
}

impl ChosenEmbedder {
    /// The embedder of `kind`: `network` is required for `onnx` and `fused` (and refused for
    /// `colour-texture`, so a model named for nothing is not silently ignored); `fuse_weight`
    /// weighs the baseline in `fused`; `mirror` adds test-time mirroring.
    pub fn new(kind: EmbedderKind, network: Option<OnnxEmbedder>, fuse_weight: f32, mirror: bool) -> Result<Self> {
        let max_distance = kind.max_distance(network.as_ref(), fuse_weight)?;
        let embedder: Box<dyn Embedder + Sync> = match (kind, network) {
            (EmbedderKind::ColourTexture, None) => Box::new(ColourTexture::default()),
            (EmbedderKind::ColourTexture, Some(n)) => {
                return Err(Error::BadOption {
                    name: "model",
                    value: n.name().to_string(),
                    message: "a model is only used by the onnx and fused embedders",
                })
            }
            (EmbedderKind::Network, Some(n)) => Box::new(n),
            (EmbedderKind::Fused, Some(n)) => {
                Box::new(Fused::new(vec![(Box::new(n), 1.0), (Box::new(ColourTexture::default()), fuse_weight)])?)
            }
            (kind, None) => return Err(kind.no_network()),
        };
        let embedder: Box<dyn Embedder + Sync> = if mirror { Box::new(Mirrored::new(embedder)) } else { embedder };
        Ok(Self { kind, embedder, max_distance, glasses_background: kind.glasses_background() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_the_rules_follow_the_kind() {
        for kind in EmbedderKind::ALL {
            assert_eq!(EmbedderKind::parse(kind.name()).expect("parse"), kind);
            assert_eq!(serde_json::to_value(kind).expect("json"), kind.name());
        }
        assert_eq!(EmbedderKind::parse("baseline").expect("alias"), EmbedderKind::ColourTexture);
        assert!(matches!(EmbedderKind::parse("sift"), Err(Error::BadOption { name: "embedder", .. })));
        assert!(!EmbedderKind::Network.glasses_background() && EmbedderKind::Fused.glasses_background());
        let base = ChosenEmbedder::new(EmbedderKind::ColourTexture, None, 0.5, true).expect("baseline");
        assert_eq!(base.max_distance, IdentifyOptions::default().max_distance);
        assert!(base.embedder.name().ends_with("+mirror"), "{}", base.embedder.name());
        assert!(matches!(
            ChosenEmbedder::new(EmbedderKind::Fused, None, 0.5, false),
            Err(Error::BadOption { name: "embedder", .. })
        ));
    }
}
