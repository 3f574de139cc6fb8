//! The node's outputs as CDR: `geometry_msgs/msg/PoseStamped` of the chosen object,
//! `visualization_msgs/msg/MarkerArray` of every superquadric (the chosen one highlighted, the
//! mesh `run --annotate` draws) and `std_msgs/msg/String` holding the answer's JSON.

use gazepick_core::io::ros2::{CdrWriter, Header, Time};
use gazepick_core::pipeline::EstimateRecord;
use gazepick_core::robot::superquadric::Superquadric;

/// The pose of `sq` (its centre and orientation) in `frame` at `stamp_ns`.
pub fn pose_stamped(stamp_ns: i64, frame: &str, sq: &Superquadric) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(&Header { stamp: Time::from_ns(stamp_ns), frame_id: frame.to_string() });
    pose(&mut w, sq.center_m, sq.rotation);
    w.finish()
}

fn pose(w: &mut CdrWriter, p: glam::DVec3, q: glam::DQuat) {
    for v in [p.x, p.y, p.z, q.x, q.y, q.z, q.w] {
        w.f64(v);
    }
}

/// `std_msgs/msg/String`.
pub fn string(s: &str) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.string(s);
    w.finish()
}

/// Marker `type` and `action` values.
const TRIANGLE_LIST: i32 = 11;
const ADD: i32 = 0;
const DELETEALL: i32 = 3;

/// The superquadrics of `e` as triangle meshes in its frame: a DELETEALL first (the previous
/// estimate's objects go), then one marker per object, `chosen` green and opaque.
pub fn marker_array(e: &EstimateRecord, stamp_ns: i64, chosen: Option<usize>) -> Vec<u8> {
    let header = Header { stamp: Time::from_ns(stamp_ns), frame_id: e.frame.clone() };
    let mut w = CdrWriter::new();
    w.u32(e.objects.len() as u32 + 1);
    marker(&mut w, &header, 0, DELETEALL, &[], [0.0; 4]);
    for o in &e.objects {
        let is_chosen = chosen == Some(o.id);
        let rgba = if is_chosen { [0.1, 0.9, 0.2, 0.95] } else { [0.3, 0.5, 0.9, 0.55] };
        marker(&mut w, &header, o.id as i32, ADD, &mesh(&o.superquadric), rgba);
    }
    w.finish()
}

/// Triangles of `sq`'s surface, as `run --annotate` draws them.
fn mesh(sq: &Superquadric) -> Vec<glam::DVec3> {
    let (ne, no) = crate::annotate::MESH_CELLS;
    sq.triangle_list(ne, no)
}

/// One `visualization_msgs/msg/Marker` (Humble's and Jazzy's layout: with `texture_resource`,
/// `texture`, `uv_coordinates` and `mesh_file`, empty).
fn marker(w: &mut CdrWriter, header: &Header, id: i32, action: i32, points: &[glam::DVec3], rgba: [f32; 4]) {
    w.header(header);
    w.string("gazepick/objects");
    w.i32(id);
    w.i32(TRIANGLE_LIST);
    w.i32(action);
    pose(w, glam::DVec3::ZERO, glam::DQuat::IDENTITY);
    for s in [1.0, 1.0, 1.0] {
        w.f64(s);
    }
    for c in rgba {
        w.f32(c);
    }
    w.i32(0); // lifetime: forever
    w.u32(0);
    w.u8(0); // frame_locked
    w.u32(points.len() as u32);
    for p in points {
        w.f64(p.x);
        w.f64(p.y);
        w.f64(p.z);
    }
    w.u32(0); // colors
    w.string(""); // texture_resource
    w.header(&Header::default()); // texture: sensor_msgs/CompressedImage
    w.string("");
    w.bytes(&[]);
    w.u32(0); // uv_coordinates
    w.string(""); // text
    w.string(""); // mesh_resource
    w.string(""); // mesh_file.filename
    w.bytes(&[]); // mesh_file.data
    w.u8(0); // mesh_use_embedded_materials
}
