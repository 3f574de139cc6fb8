//! `gazepick live`: the node. Every sample on the domain whose type the pipeline reads (depth and
//! colour images, camera infos, TF, scene frames, gaze) goes into a bounded inbox; one worker
//! feeds them, in arrival order, to the same [`LogRun`] as `gazepick run` (topics chosen by its
//! rules and flags), holding only `--hold-ms` for robot topics to interleave and
//! `--gaze-hold-ms` (none by default) for gaze: a trigger is answered as soon as the data its
//! answer reads is in. Robot frames are estimated on a second thread at a lower priority
//! ([`super::estimator`]; latest wins), so a trigger never waits behind an estimate. When the
//! inbox is full the oldest image goes (counted): the newest frames are always the ones used;
//! gaze and TF are never dropped, up to a cap of ten times the inbox (then the oldest goes,
//! counted). Answers go out on `/gazepick/answer` (JSON), the chosen object's pose on
//! `/gazepick/selected_object` when the answer is a pick, and the superquadrics on
//! `/gazepick/objects`.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use gazepick_core::io::db3::shipped_definition;
use gazepick_core::io::messages::{ChannelInfo, Message};
use gazepick_core::pipeline::{AnswerRecord, EstimateRecord, Estimated, LogRun, RunSink};
use gazepick_core::session::Action;
use zenoh::Wait;

use super::estimator::Estimator;
use super::msgs;
use super::rmw::{self, Attachment, Distro, Entity};
use super::session::{open, wall_ns, RosPublisher, ZenohArgs};
use crate::run::PipelineArgs;

/// `gazepick live` arguments.
#[derive(Debug, clap::Args)]
pub struct LiveArgs {
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Whose type hashes go in the keys published.
    #[arg(long, value_enum, default_value = "jazzy")]
    pub distro: Distro,
    /// How long a message waits for others stamped before it, ms (the latency it adds; a gaze
    /// sample also waits for the glasses' pose after it on /tf, up to 1 s).
    #[arg(long, default_value_t = 10.0)]
    pub hold_ms: f64,
    /// How long a gaze sample, and the data a trigger's answer reads, wait for messages stamped
    /// before them, ms (added to every answer's latency; messages from one publisher come in
    /// order and need none).
    #[arg(long, default_value_t = 0.0)]
    pub gaze_hold_ms: f64,
    /// Messages the inbox holds before it drops the oldest image.
    #[arg(long, default_value_t = 256)]
    pub queue: usize,
    /// Print the counters this often, s.
    #[arg(long, default_value_t = 10.0)]
    pub stats_every_s: f64,
    /// Stop after this long, s (default: on Ctrl-C).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Stop once nothing has arrived for this long after the first message, s.
    #[arg(long)]
    pub idle_exit_s: Option<f64>,
    /// Print each answer as a JSON line, and the run's report (as `run --json`) at the end.
    #[arg(long)]
    pub json: bool,
}

/// What the inbox holds: one sample.
struct Incoming {
    /// Whether it came with an rmw_zenoh attachment.
    attached: bool,
    topic: String,
    ros_type: String,
    data: Vec<u8>,
    arrived: Instant,
    wall_ns: i64,
}

/// Counters by topic, and when each gaze sample came.
#[derive(Default)]
struct Inbox {
    queue: VecDeque<Incoming>,
    received: BTreeMap<String, u64>,
    dropped: BTreeMap<String, u64>,
    /// The last gaze samples' header stamps and arrival times (the latency's start).
    gaze_arrival: VecDeque<(i64, Instant)>,
    last_arrival: Option<Instant>,
    /// Samples whose attachment is missing or not rmw_zenoh's (taken all the same), by topic.
    no_attachment: BTreeMap<String, u64>,
    /// Robot estimates made on the estimator thread, for the worker.
    estimated: VecDeque<gazepick_core::Result<Estimated>>,
}

fn is_image(ros_type: &str) -> bool {
    matches!(ros_type, "sensor_msgs/msg/Image" | "sensor_msgs/msg/CompressedImage")
}

fn is_gaze(ros_type: &str) -> bool {
    matches!(ros_type, "gazepick_msgs/msg/Gaze" | "geometry_msgs/msg/PointStamped")
}

/// The header stamp at the start of a CDR message that begins with a `std_msgs/Header`.
fn header_stamp_ns(cdr: &[u8]) -> Option<i64> {
    let sec = i32::from_le_bytes(cdr.get(4..8)?.try_into().ok()?);
    let nsec = u32::from_le_bytes(cdr.get(8..12)?.try_into().ok()?);
    Some(i64::from(sec) * 1_000_000_000 + i64::from(nsec))
}

impl Inbox {
    fn push(&mut self, m: Incoming, capacity: usize) {
        *self.received.entry(m.topic.clone()).or_default() += 1;
        if !m.attached {
            *self.no_attachment.entry(m.topic.clone()).or_default() += 1;
        }
        self.last_arrival = Some(m.arrived);
        if is_gaze(&m.ros_type) {
            if let Some(s) = header_stamp_ns(&m.data) {
                self.gaze_arrival.push_back((s, m.arrived));
                if self.gaze_arrival.len() > 4096 {
                    self.gaze_arrival.pop_front();
                }
            }
        }
        if self.queue.len() >= capacity {
            // Latest wins: the oldest image goes; gaze, TF and infos are small and go only past
            // ten times the capacity (a flood the worker cannot keep up with).
            let victim = self.queue.iter().position(|q| is_image(&q.ros_type));
            let victim = victim.or((self.queue.len() >= 10 * capacity).then_some(0));
            match victim {
                Some(i) => {
                    if let Some(v) = self.queue.remove(i) {
                        *self.dropped.entry(v.topic).or_default() += 1;
                    }
                }
                None if is_image(&m.ros_type) => {
                    *self.dropped.entry(m.topic).or_default() += 1;
                    return;
                }
                None => {}
            }
        }
        self.queue.push_back(m);
    }
}

/// Publishes what the run gives, and measures it.
struct Sink {
    answer: RosPublisher,
    selected: RosPublisher,
    objects: RosPublisher,
    inbox: Arc<(Mutex<Inbox>, Condvar)>,
    json: bool,
    /// The frame results should be in, and whether a frame without TF to it was reported.
    base_frame: String,
    warned_frame: bool,
    latencies_ms: Vec<f64>,
    extra_ms: Vec<f64>,
    /// Each measured answer's trigger stamp, latency and extra over its compute, ms.
    measured: Vec<(i64, f64, f64)>,
    answered: u64,
    picks: u64,
    errors: Vec<String>,
}

impl Sink {
    fn keep(&mut self, r: Result<()>) {
        if let Err(e) = r {
            if self.errors.len() < 5 {
                eprintln!("warning: publishing: {e}");
            }
            self.errors.push(e.to_string());
        }
    }
}

impl RunSink for Sink {
    fn estimate(&mut self, rec: &EstimateRecord, _image: &gazepick_core::base::image::RgbImage) {
        // Said when it happens (a log run says it at the end): poses are then in the camera's
        // frame, which the messages name, never a wrong pose in the base frame.
        if rec.frame != self.base_frame && !self.warned_frame {
            self.warned_frame = true;
            eprintln!(
                "warning: no TF from {:?} to {:?} at {} ns (is /tf_static published?): poses are in {:?} until it comes",
                rec.camera_frame, self.base_frame, rec.stamp_ns, rec.frame
            );
        }
        let r = self.objects.put(msgs::marker_array(rec, rec.stamp_ns, None));
        self.keep(r);
    }

    fn answer(&mut self, a: &AnswerRecord, estimate: Option<&EstimateRecord>) {
        let now = Instant::now();
        let trigger_ns = a.answer.trigger.stamp_ns;
        let arrived = {
            let inbox = self.inbox.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            inbox.gaze_arrival.iter().rev().find(|(s, _)| *s == trigger_ns).map(|(_, t)| *t)
        };
        if let Some(t) = arrived {
            let ms = now.duration_since(t).as_secs_f64() * 1e3;
            self.latencies_ms.push(ms);
            self.extra_ms.push(ms - a.compute_ms);
            self.measured.push((trigger_ns, ms, ms - a.compute_ms));
        }
        self.answered += 1;
        let json = serde_json::to_string(a).unwrap_or_default();
        let r = self.answer.put(msgs::string(&json));
        self.keep(r);
        // A pick is acted on whatever the margin rule said: the picked object's pose goes out.
        let picked = match (&a.answer.action, estimate) {
            (Action::Pick { id }, Some(e)) => e.objects.iter().find(|o| o.id == *id).map(|o| (e, o)),
            _ => None,
        };
        if let Some((e, o)) = picked {
            self.picks += 1;
            let r = self.selected.put(msgs::pose_stamped(trigger_ns, &e.frame, &o.superquadric));
            self.keep(r);
            let r = self.objects.put(msgs::marker_array(e, trigger_ns, Some(o.id)));
            self.keep(r);
        }
        if self.json {
            println!("{json}");
        } else {
            let frame = estimate.map_or("base_link", |e| e.frame.as_str());
            println!("{}", crate::run::describe(a, frame, 0));
        }
    }
}

fn declare_out(
    session: &zenoh::Session,
    args: &LiveArgs,
    zid: &str,
    id: u32,
    topic: &str,
    ty: &str,
) -> Result<RosPublisher> {
    let hash = args.distro.type_hash(ty)?;
    RosPublisher::declare(session, args.zenoh.domain, zid, id, NODE, topic, ty, hash)
}

const NODE: &str = "gazepick_live";

fn percentile(v: &[f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    Some(s[((s.len() - 1) as f64 * q).round() as usize])
}

/// `gazepick live`: returns the exit code.
pub fn live(args: &LiveArgs) -> Result<i32> {
    for (flag, ms) in [("--hold-ms", args.hold_ms), ("--gaze-hold-ms", args.gaze_hold_ms)] {
        if !(ms.is_finite() && (0.0..=10_000.0).contains(&ms)) {
            bail!("{flag} {ms}: must be in [0, 10000]");
        }
    }
    if args.queue < 8 {
        bail!("--queue {}: at least 8", args.queue);
    }
    let chosen = args.pipeline.matching.embedder()?;
    let mut opts = args.pipeline.run_options(&chosen);
    opts.log.hold_ns = (args.hold_ms * 1e6) as i64;
    opts.log.gaze_hold_ns = (args.gaze_hold_ms * 1e6) as i64;
    let session = open(&args.zenoh)?;
    let zid = session.zid().to_string();
    let domain = args.zenoh.domain;
    let node_token = session
        .liveliness()
        .declare_token(rmw::liveliness_key(domain, &zid, 0, NODE, Entity::Node, None)?)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let inbox: Arc<(Mutex<Inbox>, Condvar)> = Arc::default();
    let subscriber = subscribe(&session, domain, inbox.clone(), args.queue)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // A second Ctrl-C while shutting down leaves at once.
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    })?;
    let mut sink = Sink {
        answer: declare_out(&session, args, &zid, 1, "/gazepick/answer", "std_msgs/msg/String")?,
        selected: declare_out(&session, args, &zid, 2, "/gazepick/selected_object", "geometry_msgs/msg/PoseStamped")?,
        objects: declare_out(&session, args, &zid, 3, "/gazepick/objects", "visualization_msgs/msg/MarkerArray")?,
        inbox: inbox.clone(),
        json: args.json,
        base_frame: args.pipeline.base_frame.clone(),
        warned_frame: false,
        latencies_ms: Vec::new(),
        extra_ms: Vec::new(),
        measured: Vec::new(),
        answered: 0,
        picks: 0,
        errors: Vec::new(),
    };
    eprintln!(
        "gazepick live: node /{NODE} on domain {domain} (session {zid}), listening on {}",
        if args.zenoh.listen.is_empty() { "no extra endpoint".to_string() } else { args.zenoh.listen.join(", ") }
    );
    let started = Instant::now();
    let clock = move || started.elapsed().as_secs_f64() * 1e3;
    let embedder = chosen.embedder.as_ref();
    let mut run = LogRun::new("live", None, embedder, &opts, &clock)?;
    run.defer_estimates();
    let estimator = Estimator::default();
    let mut counts = Counts::default();
    let worker = Worker { args, session: &session, zid: &zid, inbox: &inbox, stop: &stop, estimator: &estimator };
    let fusion = run.take_fusion();
    let (tokens, fusion) = std::thread::scope(|scope| {
        let feed = inbox.clone();
        let done = move |r: gazepick_core::Result<Estimated>| {
            let (lock, ready) = &*feed;
            lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner).estimated.push_back(r);
            ready.notify_one();
        };
        let thread = estimator.clone();
        let handle = scope.spawn(move || thread.serve(embedder, fusion, &clock, &done));
        let tokens = worker.serve(&mut run, &mut sink, &mut counts, started);
        estimator.stop();
        let fusion = handle.join().unwrap_or_else(|_| {
            eprintln!("warning: the estimator thread panicked");
            None
        });
        tokens.map(|t| (t, fusion))
    })?;
    run.restore_fusion(fusion);
    // The estimate in hand when the messages stopped is delivered; what was due is estimated here.
    let left: Vec<_> =
        std::mem::take(&mut inbox.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).estimated).into();
    for done in left {
        counts.add_estimated(run.add_estimated(done, &mut sink));
    }
    counts.superseded = run.superseded();
    drop(subscriber);
    eprintln!("{}", stats_line(&inbox, &sink, &counts));
    let code = report(run.finish(&mut sink), args.json, &inbox, &sink, &counts)?;
    drop(sink);
    drop(tokens);
    drop(node_token);
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(code)
}

/// What the worker counted besides the inbox's counters.
#[derive(Debug, Default)]
struct Counts {
    /// Payloads the run could not read, by topic.
    malformed: BTreeMap<String, u64>,
    /// Robot estimates delivered, and those that failed (the first error said).
    estimated: u64,
    estimate_errors: u64,
    /// Due robot frames a newer one replaced before the estimator was free.
    superseded: u64,
}

impl Counts {
    fn add_estimated(&mut self, r: gazepick_core::Result<()>) {
        match r {
            Ok(()) => self.estimated += 1,
            Err(e) => {
                if self.estimate_errors == 0 {
                    eprintln!("warning: a robot frame: {e} (skipped; later ones are counted)");
                }
                self.estimate_errors += 1;
            }
        }
    }
}

/// The worker: the inbox's samples and the estimator's results into the run.
struct Worker<'a> {
    args: &'a LiveArgs,
    session: &'a zenoh::Session,
    zid: &'a str,
    inbox: &'a Arc<(Mutex<Inbox>, Condvar)>,
    stop: &'a AtomicBool,
    estimator: &'a Estimator,
}

impl Worker<'_> {
    /// Until Ctrl-C, `--duration-s` or `--idle-exit-s` (after draining what has arrived); gives
    /// the subscriptions' liveliness tokens.
    fn serve(
        &self,
        run: &mut LogRun<'_, '_>,
        sink: &mut Sink,
        counts: &mut Counts,
        started: Instant,
    ) -> Result<Vec<zenoh::liveliness::LivelinessToken>> {
        let args = self.args;
        let mut channels: BTreeMap<(String, String), ChannelInfo> = BTreeMap::new();
        let mut tokens = Vec::new();
        let mut last_stats = Instant::now();
        loop {
            let (msg, estimated, idle) = {
                let (lock, ready) = &**self.inbox;
                let mut q = lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                if q.queue.is_empty() && q.estimated.is_empty() {
                    q = ready
                        .wait_timeout(q, Duration::from_millis(100))
                        .map(|(g, _)| g)
                        .unwrap_or_else(|e| e.into_inner().0);
                }
                let idle =
                    q.last_arrival.is_some_and(|t| args.idle_exit_s.is_some_and(|s| t.elapsed().as_secs_f64() > s));
                // An estimate first: gaze may be waiting for it.
                let estimated = q.estimated.pop_front();
                let msg = if estimated.is_none() { q.queue.pop_front() } else { None };
                (msg, estimated, idle)
            };
            let over = args.duration_s.is_some_and(|d| started.elapsed().as_secs_f64() > d);
            // Stopping drains what has arrived first.
            if (self.stop.load(Ordering::SeqCst) || idle || over) && msg.is_none() && estimated.is_none() {
                break;
            }
            if last_stats.elapsed().as_secs_f64() >= args.stats_every_s {
                last_stats = Instant::now();
                counts.superseded = run.superseded();
                eprintln!("{}", stats_line(self.inbox, sink, counts));
            }
            if let Some(done) = estimated {
                counts.add_estimated(run.add_estimated(done, sink));
            }
            if let Some(m) = msg {
                let key = (m.topic.clone(), m.ros_type.clone());
                if !channels.contains_key(&key) {
                    let id = channels.len() as u16 + 1;
                    let (channel, token) = channel_for(self.session, args, self.zid, id, &m.topic, &m.ros_type)?;
                    tokens.push(token);
                    channels.insert(key.clone(), channel);
                }
                let channel = &channels[&key];
                let log_time = u64::try_from(m.wall_ns).unwrap_or(0);
                if let Err(e) = run.push(&Message { channel, log_time, data: &m.data }, sink) {
                    let n = counts.malformed.entry(m.topic.clone()).or_default();
                    if *n == 0 {
                        eprintln!("warning: {}: {e} (skipped; later ones on this topic are counted)", m.topic);
                    }
                    *n += 1;
                }
            }
            if let Some(job) = run.next_job() {
                self.estimator.submit(job);
            }
        }
        Ok(tokens)
    }
}

/// Every sample on the domain whose type the pipeline reads, into the inbox.
fn subscribe(
    session: &zenoh::Session,
    domain: u32,
    feed: Arc<(Mutex<Inbox>, Condvar)>,
    capacity: usize,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    session
        .declare_subscriber(format!("{domain}/**"))
        .callback(move |sample| {
            let Some((topic, ros_type, _hash)) = rmw::parse_topic_key(sample.key_expr().as_str()) else { return };
            if shipped_definition(&ros_type).is_none() {
                return;
            }
            let attached = sample.attachment().is_some_and(|a| Attachment::decode(&a.to_bytes()).is_ok());
            let m = Incoming {
                attached,
                topic,
                ros_type,
                data: sample.payload().to_bytes().into_owned(),
                arrived: Instant::now(),
                wall_ns: wall_ns(),
            };
            let (lock, ready) = &*feed;
            lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push(m, capacity);
            ready.notify_one();
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// The channel a topic's samples are fed to the run on (its shipped definition), and the
/// subscription's liveliness token.
fn channel_for(
    session: &zenoh::Session,
    args: &LiveArgs,
    zid: &str,
    id: u16,
    topic: &str,
    ros_type: &str,
) -> Result<(ChannelInfo, zenoh::liveliness::LivelinessToken)> {
    let hash = args.distro.type_hash(ros_type).unwrap_or(rmw::NO_TYPE_HASH);
    let lv = rmw::liveliness_key(
        args.zenoh.domain,
        zid,
        10 + u32::from(id),
        NODE,
        Entity::Subscription,
        Some((topic, ros_type, hash)),
    )?;
    let token = session.liveliness().declare_token(lv).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let channel = ChannelInfo {
        id,
        topic: topic.to_string(),
        message_encoding: "cdr".into(),
        schema_id: id,
        schema_name: ros_type.to_string(),
        schema_encoding: "ros2msg".into(),
        schema_data: shipped_definition(ros_type).unwrap_or_default().into_bytes(),
    };
    Ok((channel, token))
}

/// Print the run's end (warnings; with `json` its report and the node's counters) and give the
/// exit code.
fn report(
    run: gazepick_core::Result<gazepick_core::pipeline::Run>,
    json: bool,
    inbox: &Arc<(Mutex<Inbox>, Condvar)>,
    sink: &Sink,
    counts: &Counts,
) -> Result<i32> {
    match run {
        Ok(r) => {
            for w in &r.report.warnings {
                eprintln!("warning: {w}");
            }
            if json {
                // Through text, so f32 fields print as `run --json` prints them (shortest form).
                let mut v: serde_json::Value = serde_json::from_str(&serde_json::to_string(&r.report)?)?;
                v["live"] = live_json(inbox, sink, counts);
                println!("{}", serde_json::to_string(&v)?);
            }
            Ok(crate::run::exit_code(&r.report))
        }
        Err(e) => {
            eprintln!("gazepick live: {e}");
            if json {
                println!("{}", serde_json::json!({"live": live_json(inbox, sink, counts), "error": e.to_string()}));
            }
            Ok(3)
        }
    }
}

fn live_json(inbox: &Arc<(Mutex<Inbox>, Condvar)>, sink: &Sink, counts: &Counts) -> serde_json::Value {
    let q = inbox.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    serde_json::json!({
        "received": q.received,
        "dropped": q.dropped,
        "malformed": counts.malformed,
        "no_attachment": q.no_attachment,
        "robot_frames": {"estimated": counts.estimated, "errors": counts.estimate_errors, "superseded": counts.superseded},
        "answered": sink.answered,
        "picks": sink.picks,
        "latency_ms": {"p50": percentile(&sink.latencies_ms, 0.5), "p99": percentile(&sink.latencies_ms, 0.99), "max": percentile(&sink.latencies_ms, 1.0), "count": sink.latencies_ms.len()},
        "extra_over_compute_ms": {"p50": percentile(&sink.extra_ms, 0.5), "p99": percentile(&sink.extra_ms, 0.99)},
        "per_answer": sink.measured.iter().map(|(t, ms, extra)| serde_json::json!({"trigger_ns": t, "latency_ms": ms, "extra_ms": extra})).collect::<Vec<_>>(),
        "publish_errors": sink.errors.len(),
    })
}

fn stats_line(inbox: &Arc<(Mutex<Inbox>, Condvar)>, sink: &Sink, counts: &Counts) -> String {
    let q = inbox.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let sum = |m: &BTreeMap<String, u64>| m.values().sum::<u64>();
    let p = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    format!(
        "live: {} received, {} dropped, {} malformed, {} in the inbox; robot frames {} estimated, {} superseded; {} answered ({} picks); trigger -> answer p50 {} ms, p99 {} ms",
        sum(&q.received),
        sum(&q.dropped),
        sum(&counts.malformed),
        q.queue.len(),
        counts.estimated,
        counts.superseded,
        sink.answered,
        sink.picks,
        p(percentile(&sink.latencies_ms, 0.5)),
        p(percentile(&sink.latencies_ms, 0.99)),
    )
}
