//! ROS 2 over Zenoh the way `rmw_zenoh` lays it out (checked against rmw_zenoh's design document
//! and its `liveliness_utils.cpp` / `attachment_helpers` sources; docs/FORMATS.md "Live"):
//!
//! - a topic's data on `<domain>/<topic without its leading slash>/<DDS type>/<type hash>`, the
//!   DDS type `pkg::msg::dds_::Name_`, the hash `RIHS01_<sha256>` (Iron on) or
//!   `TypeHashNotSupported` (Humble, which has no type hashes);
//! - each sample's attachment: the publisher's sequence number (i64 LE), the source timestamp (ns
//!   since the epoch, i64 LE) and its GID (a length-prefixed 16-byte slice), as zenoh-ext's
//!   serializer writes them;
//! - liveliness tokens `@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/
//!   <namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`, every name with `/` as `%` (`%` alone for
//!   the root), the QoS as rmw_zenoh's delimited form (empty fields where it is the default), so
//!   `ros2 node list` and `ros2 topic list` on an rmw_zenoh machine see the node and its topics.

use anyhow::{bail, Result};

/// The ROS 2 distro whose type hashes are put in keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Distro {
    /// Humble: no type hashes (`TypeHashNotSupported`).
    Humble,
    /// Jazzy (and Iron, Kilted): RIHS01 hashes.
    Jazzy,
}

/// RIHS01 hashes (Jazzy's definitions, as `rosbags` 0.11.9's `hash_rihs01` gives them; the
/// Python test recomputes them) of the types the node reads and writes.
const RIHS01: &[(&str, &str)] = &[
    ("sensor_msgs/msg/Image", "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"),
    ("sensor_msgs/msg/CompressedImage", "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a"),
    ("sensor_msgs/msg/CameraInfo", "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275"),
    ("tf2_msgs/msg/TFMessage", "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"),
    ("geometry_msgs/msg/PointStamped", "RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897"),
    ("geometry_msgs/msg/PoseStamped", "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"),
    ("visualization_msgs/msg/MarkerArray", "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf"),
    ("std_msgs/msg/String", "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"),
    ("gazepick_msgs/msg/Gaze", "RIHS01_d500967a6cfd8a85bb175de522e9753ab988464b412c7f286c78cf1b53ffd6a9"),
];

/// What rmw_zenoh on Humble puts where a hash goes.
pub const NO_TYPE_HASH: &str = "TypeHashNotSupported";

impl Distro {
    /// The type hash of `ros_type` (`sensor_msgs/msg/Image`) in keys; an error for a type whose
    /// hash this build does not know (Jazzy).
    pub fn type_hash(self, ros_type: &str) -> Result<&'static str> {
        match self {
            Self::Humble => Ok(NO_TYPE_HASH),
            Self::Jazzy => match RIHS01.iter().find(|(t, _)| *t == ros_type) {
                Some((_, h)) => Ok(h),
                None => bail!("no RIHS01 type hash known for {ros_type}: publish it with --distro humble"),
            },
        }
    }
}

/// `pkg/msg/Name` -> `pkg::msg::dds_::Name_`.
pub fn dds_type(ros_type: &str) -> Result<String> {
    match ros_type.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, kind, name] if !pkg.is_empty() && !name.is_empty() => Ok(format!("{pkg}::{kind}::dds_::{name}_")),
        _ => bail!("{ros_type:?} is not a ROS 2 type name (pkg/msg/Name)"),
    }
}

/// `pkg::msg::dds_::Name_` -> `pkg/msg/Name`; `None` for other names.
pub fn ros_type(dds: &str) -> Option<String> {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] => Some(format!("{pkg}/{kind}/{}", name.strip_suffix('_')?)),
        _ => None,
    }
}

/// The data key of `topic` carrying `ros_type`.
pub fn topic_key(domain: u32, topic: &str, ros_type: &str, hash: &str) -> Result<String> {
    let name = topic.trim_matches('/');
    if name.is_empty() || name.contains("//") || name.contains(['*', '$', '#', '?']) {
        bail!("{topic:?} is not a ROS topic name");
    }
    Ok(format!("{domain}/{name}/{}/{hash}", dds_type(ros_type)?))
}

/// What a received key says: the topic (with its leading slash), the ROS type and the hash.
pub fn parse_topic_key(key: &str) -> Option<(String, String, String)> {
    let mut parts: Vec<&str> = key.split('/').collect();
    if parts.len() < 4 {
        return None;
    }
    let hash = parts.pop()?.to_string();
    let ros = ros_type(parts.pop()?)?;
    let topic = format!("/{}", parts[1..].join("/"));
    Some((topic, ros, hash))
}

/// The attachment of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number, from 1.
    pub sequence_number: i64,
    /// When it was published, ns since the epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID.
    pub source_gid: [u8; 16],
}

impl Attachment {
    /// The bytes: two little-endian i64s, then the GID as a slice (LEB128 length 16, 16 bytes).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(33);
        out.extend(self.sequence_number.to_le_bytes());
        out.extend(self.source_timestamp_ns.to_le_bytes());
        out.push(16);
        out.extend(self.source_gid);
        out
    }

    /// Read the bytes [`Attachment::encode`] writes.
    pub fn decode(bytes: &[u8]) -> Result<Self> {
        if bytes.len() != 33 || bytes[16] != 16 {
            bail!(
                "an rmw_zenoh attachment is 33 bytes (i64, i64, 16-byte GID), not {} bytes {:02x?}",
                bytes.len(),
                &bytes[..bytes.len().min(20)]
            );
        }
        let i64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(b)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..33]);
        Ok(Self { sequence_number: i64_at(0), source_timestamp_ns: i64_at(8), source_gid: gid })
    }
}

/// A name as rmw_zenoh puts it in a liveliness key: `/` as `%` (so `/` alone is `%`).
pub fn mangle(name: &str) -> String {
    if name.is_empty() {
        return "%".into();
    }
    name.replace('/', "%")
}

/// rmw_zenoh's key form of the default QoS (reliable, volatile, keep last 10): every field at
/// its default is left empty.
pub const DEFAULT_QOS: &str = "::,:,:,:,,";

/// A liveliness entity of the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entity {
    /// The node itself (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

/// The liveliness token of an entity of node `node` (namespace `/`) in session `zid`.
pub fn liveliness_key(
    domain: u32,
    zid: &str,
    entity_id: u32,
    node: &str,
    entity: Entity,
    topic: Option<(&str, &str, &str)>,
) -> Result<String> {
    let kind = match entity {
        Entity::Node => "NN",
        Entity::Publisher => "MP",
        Entity::Subscription => "MS",
    };
    let mut key = format!("@ros2_lv/{domain}/{zid}/0/{entity_id}/{kind}/%/%/{}", mangle(node));
    if let Some((name, ty, hash)) = topic {
        key.push_str(&format!("/{}/{}/{}/{DEFAULT_QOS}", mangle(name), dds_type(ty)?, hash));
    }
    Ok(key)
}

/// The GID rmw_zenoh gives an entity: a 128-bit hash of its liveliness key (XXH3 there; any
/// stable 16 bytes unique per entity work for a subscriber, which only compares them).
pub fn gid_of(liveliness: &str) -> [u8; 16] {
    use std::hash::{Hash, Hasher};
    let mut out = [0u8; 16];
    for (i, chunk) in out.chunks_mut(8).enumerate() {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        (i, liveliness).hash(&mut h);
        chunk.copy_from_slice(&h.finish().to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_types_and_attachments_are_rmw_zenohs() {
        let key = topic_key(
            0,
            "/xtion/depth/image_raw",
            "sensor_msgs/msg/Image",
            Distro::Jazzy.type_hash("sensor_msgs/msg/Image").expect("hash"),
        )
        .expect("key");
        assert_eq!(key, "0/xtion/depth/image_raw/sensor_msgs::msg::dds_::Image_/RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47");
        let (topic, ty, hash) = parse_topic_key(&key).expect("parse");
        assert_eq!((topic.as_str(), ty.as_str()), ("/xtion/depth/image_raw", "sensor_msgs/msg/Image"));
        assert!(hash.starts_with("RIHS01_"));
        assert_eq!(Distro::Humble.type_hash("anything/msg/X").expect("humble"), NO_TYPE_HASH);
        assert!(Distro::Jazzy.type_hash("nav_msgs/msg/Odometry").is_err());
        assert!(topic_key(0, "/a/*", "std_msgs/msg/String", NO_TYPE_HASH).is_err());
        assert!(dds_type("Image").is_err());
        assert_eq!(parse_topic_key("0/tf/tf2_msgs::msg::dds_::TFMessage_/x").map(|k| k.0), Some("/tf".into()));
        assert_eq!(parse_topic_key("0/tf/NotADdsType/x"), None);
        let a = Attachment { sequence_number: 7, source_timestamp_ns: 1_700_000_000_123_456_789, source_gid: [3; 16] };
        let bytes = a.encode();
        assert_eq!(bytes.len(), 33);
        assert_eq!(&bytes[..8], &7i64.to_le_bytes());
        assert_eq!(Attachment::decode(&bytes).expect("decode"), a);
        assert!(Attachment::decode(&bytes[..32]).is_err());
        let lv = liveliness_key(
            0,
            "abc",
            2,
            "gazepick_live",
            Entity::Publisher,
            Some(("/gazepick/answer", "std_msgs/msg/String", NO_TYPE_HASH)),
        )
        .expect("lv");
        assert_eq!(lv, "@ros2_lv/0/abc/0/2/MP/%/%/gazepick_live/%gazepick%answer/std_msgs::msg::dds_::String_/TypeHashNotSupported/::,:,:,:,,");
        assert_ne!(gid_of(&lv), gid_of("other"));
    }
}
