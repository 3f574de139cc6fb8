//! `gazepick run --annotate OUT.mcap`: the input log plus the results, viewable in Foxglove.
//!
//! Every input message is copied (same topics, schemas and times). Added, as Foxglove's JSON
//! message types (`json` encoding, `jsonschema` schemas named `foxglove.*`):
//!
//! | topic | type | what |
//! | --- | --- | --- |
//! | `/gazepick/robot/annotations` | `foxglove.ImageAnnotations` | each object's superquadric box and id on the robot image; at each answer, the chosen object's box in green |
//! | `/gazepick/robot/masks` | `sensor_msgs/msg/Image` (CDR, rgb8) | the robot image dimmed, each object's visible mask tinted in its colour |
//! | `/gazepick/scene` | `foxglove.SceneUpdate` | each superquadric as a triangle mesh in the base frame; the chosen one green |
//! | `/glasses/scene/annotations` | `foxglove.ImageAnnotations` | gaze point and crop box on each glasses frame a trigger used |
//! | `/gazepick/answers` | JSON | each answer as `gazepick run --json` prints it |
//!
//! Annotation stamps equal the annotated image's stamp, so Foxglove's image panel pairs them.
//! The copy is written while the run reads the log ([`Annotator`], a [`RunSink`]): nothing of the
//! log is held beyond the run's own few frames.

use std::collections::BTreeMap;
use std::io::BufWriter;

use anyhow::{Context, Result};
use gazepick_core::base::image::RgbImage;
use gazepick_core::io::mcapread::Message;
use gazepick_core::io::ros2::{Header, Image, Time};
use gazepick_core::robot::superquadric::Superquadric;
use serde_json::{json, Value};

use gazepick_core::pipeline::{AnswerRecord, EstimateRecord, RunSink};

const PALETTE: [[f64; 3]; 8] = [
    [0.90, 0.35, 0.20],
    [0.25, 0.55, 0.95],
    [0.95, 0.80, 0.20],
    [0.70, 0.35, 0.85],
    [0.30, 0.80, 0.80],
    [0.95, 0.50, 0.70],
    [0.60, 0.60, 0.60],
    [0.55, 0.35, 0.20],
];
const CHOSEN: [f64; 3] = [0.15, 0.90, 0.30];

fn colour(rgb: [f64; 3], a: f64) -> Value {
    json!({"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": a})
}

fn time(ns: i64) -> Value {
    let ns = ns.max(0);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn rect(stamp_ns: i64, b: [u32; 4], rgb: [f64; 3], thickness: f64) -> Value {
    let [u0, v0, u1, v1] = b.map(f64::from);
    json!({
        "timestamp": time(stamp_ns),
        "type": 2, // LINE_LOOP
        "points": [{"x": u0, "y": v0}, {"x": u1, "y": v0}, {"x": u1, "y": v1}, {"x": u0, "y": v1}],
        "outline_color": colour(rgb, 1.0),
        "outline_colors": [],
        "fill_color": colour(rgb, 0.0),
        "thickness": thickness,
    })
}

fn text(stamp_ns: i64, x: f64, y: f64, s: &str, rgb: [f64; 3]) -> Value {
    json!({
        "timestamp": time(stamp_ns),
        "position": {"x": x, "y": y},
        "text": s,
        "font_size": 14.0,
        "text_color": colour(rgb, 1.0),
        "background_color": colour([0.0, 0.0, 0.0], 0.6),
    })
}

fn robot_annotations(e: &EstimateRecord, chosen: Option<(usize, &str)>) -> Value {
    let mut points = Vec::new();
    let mut texts = Vec::new();
    for m in e.masks.iter().filter(|m| m.box_px.area() > 0) {
        let is_chosen = chosen.is_some_and(|c| c.0 == m.id);
        let rgb = if is_chosen { CHOSEN } else { PALETTE[m.id % PALETTE.len()] };
        points.push(rect(e.stamp_ns, m.box_px.to_array(), rgb, if is_chosen { 4.0 } else { 2.0 }));
        let label = match chosen {
            Some((id, what)) if id == m.id => format!("object {} - {what}", m.id),
            _ => format!("object {}", m.id),
        };
        texts.push(text(e.stamp_ns, f64::from(m.box_px.u0), f64::from(m.box_px.v0) - 4.0, &label, rgb));
    }
    json!({"circles": [], "points": points, "texts": texts})
}

fn mask_image(e: &EstimateRecord, image: &RgbImage) -> Vec<u8> {
    let mut out: Vec<u8> = image.data.iter().map(|&c| c / 4).collect();
    let w = image.width_px as usize;
    for m in &e.masks {
        let tint = PALETTE[m.id % PALETTE.len()].map(|c| c * 255.0);
        let b = m.crop_box_px;
        for v in b.v0..b.v1 {
            for u in b.u0..b.u1 {
                if !m.at(u, v) {
                    continue;
                }
                let i = (v as usize * w + u as usize) * 3;
                for c in 0..3 {
                    if let (Some(o), Some(&src)) = (out.get_mut(i + c), image.data.get(i + c)) {
                        *o = (0.5 * f64::from(src) + 0.5 * tint[c]) as u8;
                    }
                }
            }
        }
    }
    out
}

/// The superquadric's mesh: 12 x 24 parametric cells (`live`'s markers draw the same).
pub const MESH_CELLS: (usize, usize) = (12, 24);

fn mesh_points(sq: &Superquadric) -> Vec<Value> {
    let (ne, no) = MESH_CELLS;
    sq.triangle_list(ne, no).iter().map(|q| json!({"x": q.x, "y": q.y, "z": q.z})).collect()
}

fn scene_update(e: &EstimateRecord, stamp_ns: i64, chosen: Option<usize>) -> Value {
    let identity =
        json!({"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
    let entities: Vec<Value> = e
        .objects
        .iter()
        .map(|o| {
            let is_chosen = chosen == Some(o.id);
            let rgb = if is_chosen { CHOSEN } else { PALETTE[o.id % PALETTE.len()] };
            let c = o.superquadric.center_m;
            let top = c + glam::DVec3::Z * (o.superquadric.size_m[2] + 0.03);
            json!({
                "timestamp": time(stamp_ns),
                "frame_id": e.frame,
                "id": format!("object-{}", o.id),
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": false,
                "metadata": [
                    {"key": "size_m", "value": format!("{:?}", o.superquadric.size_m)},
                    {"key": "shape", "value": format!("{:?}", o.superquadric.shape)},
                    {"key": "yaw_rad", "value": format!("{:.4}", o.yaw_rad)},
                ],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [], "models": [],
                "triangles": [{
                    "pose": identity,
                    "points": mesh_points(&o.superquadric),
                    "color": colour(rgb, if is_chosen { 0.95 } else { 0.55 }),
                    "colors": [],
                    "indices": [],
                }],
                "texts": [{
                    "pose": {"position": {"x": top.x, "y": top.y, "z": top.z}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "billboard": true,
                    "font_size": 14.0,
                    "scale_invariant": true,
                    "color": colour(rgb, 1.0),
                    "text": if is_chosen { format!("object {} (gazed)", o.id) } else { format!("object {}", o.id) },
                }],
            })
        })
        .collect();
    json!({"deletions": [], "entities": entities})
}

fn schema(title: &str, fields: &[&str]) -> Vec<u8> {
    let props: serde_json::Map<String, Value> = fields.iter().map(|f| (f.to_string(), json!({}))).collect();
    serde_json::to_vec(&json!({"title": title, "type": "object", "properties": props})).unwrap_or_default()
}

type McapOut<'f> = mcap::Writer<BufWriter<&'f mut std::fs::File>>;

/// The annotated copy of a log, written while the run reads it: each input message copied as it
/// is read, each estimate's annotations when it is made, each answer's when it is given. Give it
/// a temporary file ([`crate::output::write_atomic`]): a failure leaves no half-written log under
/// the final name.
pub struct Annotator<'f> {
    w: McapOut<'f>,
    channels: Channels,
    /// Input schema and channel ids -> ours.
    schema_ids: BTreeMap<u16, u16>,
    channel_ids: BTreeMap<u16, u16>,
    /// The first write error (the run goes on; [`Annotator::finish`] reports it).
    error: Option<anyhow::Error>,
}

impl<'f> Annotator<'f> {
    /// Start the copy in `file`.
    pub fn new(file: &'f mut std::fs::File) -> Result<Self> {
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("gazepick ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))?;
        let channels = Channels::add(&mut w)?;
        Ok(Self { w, channels, schema_ids: BTreeMap::new(), channel_ids: BTreeMap::new(), error: None })
    }

    /// Finish the file (summary, footer); the first error of the copy if there was one.
    pub fn finish(mut self) -> Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.w.finish()?;
        Ok(())
    }

    fn keep(&mut self, r: Result<()>) {
        if let Err(e) = r {
            self.error.get_or_insert(e);
        }
    }

    /// Copy one input message (its schema and channel added the first time).
    fn copy(&mut self, m: &Message<'_>) -> Result<()> {
        let ch = m.channel;
        let id = match self.channel_ids.get(&ch.id) {
            Some(&id) => id,
            None => {
                let schema_id = match (ch.schema_id, self.schema_ids.get(&ch.schema_id)) {
                    (0, _) => 0,
                    (_, Some(&s)) => s,
                    (sid, None) => {
                        let s = self.w.add_schema(&ch.schema_name, &ch.schema_encoding, &ch.schema_data)?;
                        self.schema_ids.insert(sid, s);
                        s
                    }
                };
                let id = self.w.add_channel(schema_id, &ch.topic, &ch.message_encoding, &BTreeMap::new())?;
                self.channel_ids.insert(ch.id, id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: 0,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        self.w.write_to_known_channel(&header, m.data).context("copying the input log")?;
        Ok(())
    }

    fn put(&mut self, ch: u16, at_ns: i64, data: &[u8]) -> Result<()> {
        let t = at_ns.max(0) as u64;
        self.w.write_to_known_channel(
            &mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: t, publish_time: t },
            data,
        )?;
        Ok(())
    }

    /// An estimate at its stamp: annotations, superquadrics and the masks image.
    fn write_estimate(&mut self, e: &EstimateRecord, image: &RgbImage) -> Result<()> {
        let c = self.channels;
        self.put(c.robot_ann, e.stamp_ns, &serde_json::to_vec(&robot_annotations(e, None))?)?;
        self.put(c.scene, e.stamp_ns, &serde_json::to_vec(&scene_update(e, e.stamp_ns, None))?)?;
        let img = Image {
            header: Header { stamp: Time::from_ns(e.stamp_ns), frame_id: e.camera_frame.clone() },
            height: image.height_px,
            width: image.width_px,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 3 * image.width_px,
            data: mask_image(e, image),
        };
        self.put(c.masks, e.stamp_ns, &img.encode())
    }

    /// An answer when it was given: the chosen object highlighted on `e` (the estimate it was
    /// answered against), the glasses crops boxed, the answer as JSON.
    fn write_answer(&mut self, a: &AnswerRecord, e: Option<&EstimateRecord>) -> Result<()> {
        let c = self.channels;
        let t = &a.answer.trigger;
        let at = t.stamp_ns + ((a.waited_ms + a.compute_ms) * 1e6) as i64;
        if let Some(e) = e {
            let label = format!("gazed (trigger {})", t.id);
            let chosen = a.answer.chosen().map(|id| (id, label.as_str()));
            self.put(c.robot_ann, at, &serde_json::to_vec(&robot_annotations(e, chosen))?)?;
            self.put(c.scene, at, &serde_json::to_vec(&scene_update(e, at, a.answer.chosen()))?)?;
        }
        for crop in &a.crops {
            let v = json!({
                "circles": [{
                    "timestamp": time(crop.stamp_ns),
                    "position": {"x": crop.gaze_px[0], "y": crop.gaze_px[1]},
                    "diameter": 24.0,
                    "thickness": 3.0,
                    "fill_color": colour(CHOSEN, 0.2),
                    "outline_color": colour(CHOSEN, 1.0),
                }],
                "points": [rect(crop.stamp_ns, crop.box_px, CHOSEN, 2.0)],
                "texts": [text(crop.stamp_ns, f64::from(crop.box_px[0]), f64::from(crop.box_px[1]) - 4.0, &format!("trigger {}", t.id), CHOSEN)],
            });
            self.put(c.glasses_ann, crop.stamp_ns, &serde_json::to_vec(&v)?)?;
        }
        self.put(c.answers, at, &serde_json::to_vec(a)?)
    }
}

impl RunSink for Annotator<'_> {
    fn message(&mut self, msg: &Message<'_>) {
        if self.error.is_none() {
            let r = self.copy(msg);
            self.keep(r);
        }
    }
    fn estimate(&mut self, rec: &EstimateRecord, image: &RgbImage) {
        if self.error.is_none() {
            let r = self.write_estimate(rec, image);
            self.keep(r);
        }
    }
    fn answer(&mut self, answer: &AnswerRecord, estimate: Option<&EstimateRecord>) {
        if self.error.is_none() {
            let r = self.write_answer(answer, estimate);
            self.keep(r);
        }
    }
}

/// The channels the results go on.
#[derive(Clone, Copy)]
struct Channels {
    robot_ann: u16,
    masks: u16,
    scene: u16,
    glasses_ann: u16,
    answers: u16,
}

impl Channels {
    /// Add the results' schemas and channels to `w`.
    fn add(w: &mut McapOut<'_>) -> Result<Self> {
        let none = BTreeMap::new();
        let ann_schema = w.add_schema(
            "foxglove.ImageAnnotations",
            "jsonschema",
            &schema("foxglove.ImageAnnotations", &["circles", "points", "texts"]),
        )?;
        let scene_schema = w.add_schema(
            "foxglove.SceneUpdate",
            "jsonschema",
            &schema("foxglove.SceneUpdate", &["deletions", "entities"]),
        )?;
        let answer_schema = w.add_schema(
            "gazepick/Answer",
            "jsonschema",
            &schema("gazepick/Answer", &["trigger", "outcome", "object", "crops"]),
        )?;
        let image_schema =
            w.add_schema("sensor_msgs/msg/Image", "ros2msg", gazepick_core::io::ros2::image_schema().as_bytes())?;
        let robot_ann = w.add_channel(ann_schema, "/gazepick/robot/annotations", "json", &none)?;
        let masks_ch = w.add_channel(image_schema, "/gazepick/robot/masks", "cdr", &none)?;
        let scene_ch = w.add_channel(scene_schema, "/gazepick/scene", "json", &none)?;
        let glasses_ann = w.add_channel(ann_schema, "/glasses/scene/annotations", "json", &none)?;
        let answers_ch = w.add_channel(answer_schema, "/gazepick/answers", "json", &none)?;
        Ok(Self { robot_ann, masks: masks_ch, scene: scene_ch, glasses_ann, answers: answers_ch })
    }
}
