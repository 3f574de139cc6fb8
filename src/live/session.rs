//! The Zenoh session both `live` and `play` open: a peer (default) or a client of a router,
//! with explicit endpoints, and the retry a robot's start-up order needs.

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use zenoh::Wait;

use super::rmw::{self, Attachment, Entity};

/// How to reach the other side.
#[derive(Debug, Clone, clap::Args)]
pub struct ZenohArgs {
    /// Connect to this Zenoh endpoint (a router: rmw_zenoh's default is `tcp/localhost:7447`;
    /// or another peer). Repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Listen on this endpoint too (e.g. `tcp/0.0.0.0:7448`, for peers that connect here).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Run as a client of the router(s) named by --connect instead of a peer.
    #[arg(long)]
    pub client: bool,
    /// Find peers by UDP multicast scouting too (off: only the endpoints named).
    #[arg(long)]
    pub multicast: bool,
    /// ROS domain id (the first chunk of every key).
    #[arg(long, default_value_t = 0)]
    pub domain: u32,
    /// Give up after this long when a --connect endpoint cannot be reached, s.
    #[arg(long, default_value_t = 30.0)]
    pub connect_timeout_s: f64,
}

/// Open the session, retrying every second while the endpoints to connect to are not up, until
/// `--connect-timeout-s`. Errors name the endpoints.
pub fn open(args: &ZenohArgs) -> Result<zenoh::Session> {
    if !(args.connect_timeout_s.is_finite() && args.connect_timeout_s >= 0.0) {
        bail!("--connect-timeout-s {}: not a duration", args.connect_timeout_s);
    }
    if args.client && args.connect.is_empty() {
        bail!("--client needs a router to connect to (--connect tcp/HOST:7447)");
    }
    let mut config = zenoh::Config::default();
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config.insert_json5(key, &value).map_err(|e| anyhow::anyhow!("zenoh config {key} = {value}: {e}"))
    };
    set(&mut config, "mode", format!("{:?}", if args.client { "client" } else { "peer" }))?;
    set(&mut config, "connect/endpoints", serde_json::to_string(&args.connect)?)?;
    set(&mut config, "listen/endpoints", serde_json::to_string(&args.listen)?)?;
    set(&mut config, "scouting/multicast/enabled", args.multicast.to_string())?;
    // Fail at once when a named endpoint is down, so the retry below says so and counts.
    if !args.connect.is_empty() {
        set(&mut config, "connect/timeout_ms", "2000".into())?;
        set(&mut config, "connect/exit_on_failure", "true".into())?;
    }
    let start = Instant::now();
    let mut tries = 0;
    loop {
        tries += 1;
        match zenoh::open(config.clone()).wait() {
            Ok(s) => return Ok(s),
            Err(e) if start.elapsed().as_secs_f64() < args.connect_timeout_s => {
                if tries == 1 {
                    eprintln!("waiting for {}: {e} (retrying every second)", args.connect.join(", "));
                }
                std::thread::sleep(Duration::from_secs(1));
            }
            Err(e) => {
                return Err(anyhow::anyhow!("{e}")).with_context(|| {
                    format!(
                        "no Zenoh session: could not reach {} within {:.0} s ({tries} tries); is the router (zenohd, or rmw_zenoh's rmw_zenohd) running?",
                        if args.connect.is_empty() { "any peer".to_string() } else { args.connect.join(", ") },
                        args.connect_timeout_s
                    )
                })
            }
        }
    }
}

/// A ROS 2 publisher as rmw_zenoh makes one: the Zenoh publisher on the topic's key, its
/// liveliness token, and the attachment every sample carries.
pub struct RosPublisher {
    publisher: zenoh::pubsub::Publisher<'static>,
    _token: zenoh::liveliness::LivelinessToken,
    gid: [u8; 16],
    sequence: i64,
    /// Samples sent.
    pub sent: u64,
}

impl RosPublisher {
    /// Declare `topic` of `ros_type` (its type hash `hash`) for node `node`, entity `entity_id`.
    #[allow(clippy::too_many_arguments)]
    pub fn declare(
        session: &zenoh::Session,
        domain: u32,
        zid: &str,
        entity_id: u32,
        node: &str,
        topic: &str,
        ros_type: &str,
        hash: &str,
    ) -> Result<Self> {
        let key = rmw::topic_key(domain, topic, ros_type, hash)?;
        let lv = rmw::liveliness_key(domain, zid, entity_id, node, Entity::Publisher, Some((topic, ros_type, hash)))?;
        let publisher = session
            .declare_publisher(key.clone())
            .priority(priority_of(ros_type))
            .wait()
            .map_err(|e| anyhow::anyhow!("{key}: {e}"))?;
        let token = session.liveliness().declare_token(lv.clone()).wait().map_err(|e| anyhow::anyhow!("{lv}: {e}"))?;
        Ok(Self { publisher, _token: token, gid: rmw::gid_of(&lv), sequence: 0, sent: 0 })
    }

    /// Publish one CDR payload with the next sequence number, stamped now.
    pub fn put(&mut self, data: Vec<u8>) -> Result<()> {
        self.sequence += 1;
        let a = Attachment { sequence_number: self.sequence, source_timestamp_ns: wall_ns(), source_gid: self.gid };
        self.publisher.put(data).attachment(a.encode()).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        self.sent += 1;
        Ok(())
    }
}

/// Images at Zenoh's default priority, everything else (gaze, TF, camera infos, answers) one
/// above it. Zenoh keeps a transmit queue per priority, so a small message never waits behind a
/// frame, nor is dropped with one when the link is congested (rmw_zenoh's congestion control is
/// "drop"): one `play` session carries a robot's and a wearer's topics together, which on a robot
/// come from different processes.
fn priority_of(ros_type: &str) -> zenoh::qos::Priority {
    match ros_type {
        "sensor_msgs/msg/Image" | "sensor_msgs/msg/CompressedImage" => zenoh::qos::Priority::Data,
        _ => zenoh::qos::Priority::DataHigh,
    }
}

/// Now, ns since the epoch.
pub fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}
