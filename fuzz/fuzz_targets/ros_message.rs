//! Message bytes through the schema-driven decoder, in both wire formats, for the schemas the
//! robot log uses (ROS 2 texts from core::ros2; the decoder reads ROS 1 texts the same way).
#![no_main]
use gazepick_core::io::rosmsg::{Schema, Wire};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&selector, body)) = data.split_first() else { return };
    let (name, text) = match selector % 5 {
        0 => ("sensor_msgs/msg/Image", gazepick_core::io::ros2::image_schema()),
        1 => ("sensor_msgs/msg/CameraInfo", gazepick_core::io::ros2::camera_info_schema()),
        2 => ("tf2_msgs/msg/TFMessage", gazepick_core::io::ros2::tf_message_schema()),
        3 => ("sensor_msgs/msg/CompressedImage", gazepick_core::io::ros2::compressed_image_schema()),
        _ => ("gazepick_msgs/msg/Gaze", gazepick_core::io::ros2::gaze_schema()),
    };
    let Ok(schema) = Schema::parse(name, &text) else { return };
    let wire = if selector & 0x80 != 0 { Wire::Ros1 } else { Wire::Cdr };
    if let Ok(v) = schema.decode(body, wire) {
        let _ = gazepick_core::io::log::image_from_value(&v, "fuzz");
        let _ = gazepick_core::io::log::image_from_compressed(&v, "fuzz");
        let _ = gazepick_core::io::log::camera_info_from_value(&v, "fuzz");
        let _ = gazepick_core::io::log::transforms_from_value(&v, "fuzz");
    }
    // The schema text itself is untrusted too.
    if let Ok(text) = std::str::from_utf8(body) {
        let _ = Schema::parse("fuzz/Thing", text);
    }
});
