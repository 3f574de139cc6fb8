//! Human and machine output of an estimate. The JSON layout is the stable interface documented in
//! docs/FORMATS.md.

use gazepick_core::robot::estimate::SceneEstimate;
use serde_json::{json, Value};

fn r(x: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

/// The documented JSON.
pub fn scene_json(est: &SceneEstimate) -> Value {
    let p = &est.plane.plane;
    let objects: Vec<Value> = est
        .objects
        .iter()
        .map(|o| {
            let s = &o.superquadric;
            let q = s.rotation;
            json!({
                "id": o.id,
                "center_m": [r(s.center_m.x, 5), r(s.center_m.y, 5), r(s.center_m.z, 5)],
                "yaw_rad": r(o.yaw_rad, 5),
                "size_m": s.size_m.map(|v| r(v, 5)),
                "shape": s.shape.map(|v| r(v, 4)),
                "orientation_xyzw": [r(q.x, 6), r(q.y, 6), r(q.z, 6), r(q.w, 6)],
                "points": o.points,
                "height_m": r(o.height_m, 5),
                "rms_m": r(o.rms_m, 6),
                "iterations": o.iterations,
                "supported_by": o.supported_by,
            })
        })
        .collect();
    let t = &est.timing;
    json!({
        "plane": {
            "normal": [r(p.normal.x as f64, 6), r(p.normal.y as f64, 6), r(p.normal.z as f64, 6)],
            "offset_m": r(p.offset_m as f64, 5),
            "inliers": est.plane.inliers,
        },
        "objects": objects,
        "timing_ms": {
            "prepare": r(t.prepare_ms, 3),
            "plane": r(t.plane_ms, 3),
            "cluster": r(t.cluster_ms, 3),
            "fit": r(t.fit_ms, 3),
            "total": r(t.total_ms, 3),
        },
    })
}

/// A fixed-width table for terminals.
pub fn scene_table(est: &SceneEstimate) -> String {
    let p = &est.plane.plane;
    let mut out = format!(
        "table plane: normal [{:.4}, {:.4}, {:.4}], offset {:.4} m, {} inliers\n",
        p.normal.x, p.normal.y, p.normal.z, p.offset_m, est.plane.inliers
    );
    out += &format!(
        "{:>3} {:>24} {:>8} {:>7} {:>7} {:>7} {:>5} {:>5} {:>7} {:>7}\n",
        "id", "centre (m)", "yaw(deg)", "a1(mm)", "a2(mm)", "a3(mm)", "e1", "e2", "points", "top(mm)"
    );
    for o in &est.objects {
        let s = &o.superquadric;
        out += &format!(
            "{:>3} {:>24} {:>8.1} {:>7.1} {:>7.1} {:>7.1} {:>5.2} {:>5.2} {:>7} {:>7.1}\n",
            o.id,
            format!("[{:.3}, {:.3}, {:.3}]", s.center_m.x, s.center_m.y, s.center_m.z),
            o.yaw_rad.to_degrees(),
            s.size_m[0] * 1e3,
            s.size_m[1] * 1e3,
            s.size_m[2] * 1e3,
            s.shape[0],
            s.shape[1],
            o.points,
            o.height_m * 1e3
        );
    }
    if est.objects.is_empty() {
        out += "(no objects on the table)\n";
    }
    out += &format!(
        "time: {:.2} ms total ({:.2} plane, {:.2} clusters, {:.2} fits)\n",
        est.timing.total_ms, est.timing.plane_ms, est.timing.cluster_ms, est.timing.fit_ms
    );
    out
}
