//! `gazepick play LOG`: a log's messages published over Zenoh on rmw_zenoh's keys at the
//! recorded rate, so `gazepick live` (or any rmw_zenoh node) can be tried without a robot. ROS 2
//! messages go as they are; a ROS 1 bag's (or ROS 1 MCAP's) are decoded with the definitions
//! they carry and written as their ROS 2 twins (CDR, by the definitions we ship:
//! [`gazepick_core::io::rosmsg::Schema::encode_cdr`]). The messages keep their own stamps;
//! `/tf_static` and camera infos are sent again every second, as latched topics reach a late
//! subscriber.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use gazepick_core::io::db3::shipped_definition;
use gazepick_core::io::messages::{open_log, stream_messages, ChannelInfo, Flow, MAX_RECORD_BYTES};
use gazepick_core::io::rosmsg::{Schema, Wire};
use zenoh::Wait;

use super::rmw::{self, Distro, Entity};
use super::session::{open, RosPublisher, ZenohArgs};

/// `gazepick play` arguments.
#[derive(Debug, clap::Args)]
pub struct PlayArgs {
    /// The log: MCAP, a ROS 1 bag, or a rosbag2 bag (.db3 or folder).
    pub log: PathBuf,
    /// Playback rate (2: twice as fast).
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Start again at the end, until interrupted.
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Skip the log's first seconds.
    #[arg(long = "start", default_value_t = 0.0)]
    pub start_s: f64,
    /// Wait this long after connecting before the first message (for subscribers to join), s.
    #[arg(long, default_value_t = 1.0)]
    pub wait_s: f64,
    /// Whose type hashes go in the keys.
    #[arg(long, value_enum, default_value = "jazzy")]
    pub distro: Distro,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// Whether a topic is latched on a robot (published once, kept for late subscribers).
fn latched(topic: &str) -> bool {
    topic == "/tf_static" || topic.ends_with("camera_info")
}

/// A ROS 1 topic's messages as ROS 2 ones: its own definition and the ROS 2 twin's.
struct Ros1ToCdr {
    ros1: Schema,
    ros2: Schema,
    ros2_type: String,
}

/// The ROS 2 type name of a ROS 1 one (`sensor_msgs/Image` -> `sensor_msgs/msg/Image`).
fn ros2_type_of(ros1: &str) -> String {
    match ros1.split_once('/') {
        Some((pkg, ty)) if !ty.contains('/') => format!("{pkg}/msg/{ty}"),
        _ => ros1.to_string(),
    }
}

/// How a channel's messages are published: as they are (ROS 2 CDR), converted (ROS 1, a type we
/// ship the ROS 2 definition of), or not (`None`, with the reason).
enum Route {
    Cdr,
    Convert(Box<Ros1ToCdr>),
    Skip(&'static str),
}

fn route(ch: &ChannelInfo) -> Result<Route> {
    if ch.message_encoding == "cdr" && ch.schema_encoding == "ros2msg" {
        return Ok(Route::Cdr);
    }
    if ch.message_encoding != "ros1" || ch.schema_encoding != "ros1msg" {
        return Ok(Route::Skip("neither ROS 2 CDR nor ROS 1"));
    }
    let ros2_type = ros2_type_of(&ch.schema_name);
    let Some(def) = shipped_definition(&ros2_type) else {
        return Ok(Route::Skip("a ROS 1 type without a shipped ROS 2 twin"));
    };
    let text = String::from_utf8_lossy(&ch.schema_data);
    let ros1 = Schema::parse(&ch.schema_name, &text)
        .with_context(|| format!("the definition of {} on {}", ch.schema_name, ch.topic))?;
    let ros2 = Schema::parse(&ros2_type, &def)?;
    Ok(Route::Convert(Box::new(Ros1ToCdr { ros1, ros2, ros2_type })))
}

/// `gazepick play`: returns the exit code.
pub fn play(args: &PlayArgs) -> Result<i32> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 1000.0) {
        bail!("--rate {}: must be in (0, 1000]", args.rate);
    }
    let seconds = |s: f64| s.is_finite() && s >= 0.0;
    if !(seconds(args.start_s) && seconds(args.wait_s)) {
        bail!("--start and --wait-s must be non-negative seconds");
    }
    // The log first: a bad path is an error before any network (and this is the first pass's).
    let mut opened = Some(open_log(&args.log)?);
    let session = open(&args.zenoh)?;
    let zid = session.zid().to_string();
    let domain = args.zenoh.domain;
    let node = "gazepick_play";
    let _node_token = session
        .liveliness()
        .declare_token(rmw::liveliness_key(domain, &zid, 0, node, Entity::Node, None)?)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    std::thread::sleep(Duration::from_secs_f64(args.wait_s));
    let mut topics: BTreeMap<String, RosPublisher> = BTreeMap::new();
    let mut skipped: BTreeMap<String, u64> = BTreeMap::new();
    let mut routes: BTreeMap<String, Route> = BTreeMap::new();
    let mut converted: BTreeMap<String, u64> = BTreeMap::new();
    let mut passes = 0;
    loop {
        passes += 1;
        let log = match opened.take() {
            Some(log) => log,
            None => open_log(&args.log)?,
        };
        let mut first_ns: Option<i64> = None;
        let mut t0: Option<(i64, Instant)> = None;
        let mut latch: BTreeMap<String, Vec<u8>> = BTreeMap::new();
        let mut last_latch = Instant::now();
        let mut failed: Option<anyhow::Error> = None;
        stream_messages(log, MAX_RECORD_BYTES, |m| {
            let ch = m.channel;
            if !routes.contains_key(&ch.topic) {
                match route(ch) {
                    Ok(r) => routes.insert(ch.topic.clone(), r),
                    Err(e) => {
                        failed = Some(e);
                        return Ok(Flow::Stop);
                    }
                };
            }
            let t = i64::try_from(m.log_time).unwrap_or(i64::MAX);
            let (data, ros_type): (Cow<'_, [u8]>, &str) = match &routes[&ch.topic] {
                Route::Cdr => (Cow::Borrowed(m.data), ch.schema_name.as_str()),
                Route::Convert(c) => {
                    let cdr = c.ros1.decode(m.data, Wire::Ros1).and_then(|v| c.ros2.encode_cdr(&v));
                    match cdr {
                        Ok(cdr) => {
                            *converted
                                .entry(format!("{} ({} -> {})", ch.topic, ch.schema_name, c.ros2_type))
                                .or_default() += 1;
                            (Cow::Owned(cdr), c.ros2_type.as_str())
                        }
                        Err(e) => {
                            failed = Some(anyhow::anyhow!("{} at {t} ns: {e}", ch.topic));
                            return Ok(Flow::Stop);
                        }
                    }
                }
                Route::Skip(why) => {
                    *skipped
                        .entry(format!("{} ({}, {}: {why})", ch.topic, ch.schema_name, ch.message_encoding))
                        .or_default() += 1;
                    return Ok(Flow::Go);
                }
            };
            let first = *first_ns.get_or_insert(t);
            if t < first.saturating_add((args.start_s * 1e9) as i64) {
                return Ok(Flow::Go);
            }
            let (log0, wall0) = *t0.get_or_insert((t, Instant::now()));
            let due = wall0 + Duration::from_secs_f64(((t - log0).max(0) as f64 * 1e-9) / args.rate);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            let key = (ch.topic.clone(), ros_type.to_string());
            if !topics.contains_key(&key.0) {
                let hash = args.distro.type_hash(&key.1).unwrap_or(rmw::NO_TYPE_HASH);
                let id = topics.len() as u32 + 1;
                match RosPublisher::declare(&session, domain, &zid, id, node, &key.0, &key.1, hash) {
                    Ok(t) => {
                        topics.insert(key.0.clone(), t);
                    }
                    Err(e) => {
                        failed = Some(e);
                        return Ok(Flow::Stop);
                    }
                }
            }
            let sent = topics.get_mut(&key.0).map(|t| t.put(data.to_vec()));
            if let Some(Err(e)) = sent {
                failed = Some(e);
                return Ok(Flow::Stop);
            }
            if latched(&ch.topic) {
                latch.insert(ch.topic.clone(), data.to_vec());
            }
            if last_latch.elapsed() >= Duration::from_secs(1) {
                last_latch = Instant::now();
                for (topic, data) in &latch {
                    if let Some(Err(e)) = topics.get_mut(topic).map(|t| t.put(data.clone())) {
                        failed = Some(e);
                        return Ok(Flow::Stop);
                    }
                }
            }
            Ok(Flow::Go)
        })
        .with_context(|| format!("reading {}", args.log.display()))?;
        if let Some(e) = failed {
            return Err(e);
        }
        if topics.is_empty() {
            bail!(
                "{}: no message to publish (ROS 2 CDR, or ROS 1 of a type the pipeline reads); skipped: {skipped:?}",
                args.log.display()
            );
        }
        if !args.repeat {
            break;
        }
    }
    for (topic, t) in &topics {
        eprintln!("published {topic}: {} messages ({passes} pass(es))", t.sent);
    }
    for (what, n) in &converted {
        eprintln!("converted {what}: {n} messages");
    }
    for (what, n) in &skipped {
        eprintln!("skipped {what}: {n} messages");
    }
    drop(topics);
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(0)
}
