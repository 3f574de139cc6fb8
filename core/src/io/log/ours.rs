//! Our own ROS 2 messages (what [`crate::io::ros2`] writes) read back through their `ros2msg`
//! schema texts by the same schema-driven CDR decoder that reads a log ([`crate::io::rosmsg`]):
//! tests and tools that rewrite logs decode with these, so the writer is checked against the
//! real reader on every use, and there is one CDR reader in the crate.

use crate::error::Error;
use crate::io::log::decode::{camera_info_from_value, field, header_of, image_from_value, num, CAMERA_INFO};
use crate::io::ros2::{
    camera_info_schema, compressed_image_schema, gaze_schema, image_schema, tf_message_schema, CameraInfo,
    CompressedImage, Gaze, Image, TfMessage, TransformStamped,
};
use crate::io::rosmsg::{Schema, Value, Wire};
use crate::Result;

/// Decode `bytes` (CDR) as the message `name` of schema text `schema`.
fn decode(name: &str, schema: &str, bytes: &[u8]) -> Result<Value> {
    let s = Schema::parse(name, schema).map_err(|e| Error::Log { topic: name.into(), message: e.to_string() })?;
    s.decode(bytes, Wire::Cdr).map_err(|e| Error::Log { topic: name.into(), message: e.to_string() })
}

/// `f64` values of `names[0]` as an array of `N`.
fn array<const N: usize>(v: &Value, name: &str, ty: &str) -> Result<[f64; N]> {
    let a = field(v, &[name], ty, ty)?.as_f64s().unwrap_or_default();
    a.try_into().map_err(|a: Vec<f64>| Error::Log {
        topic: ty.into(),
        message: format!("{ty}.{name} has {} values, not {N}", a.len()),
    })
}

/// `sensor_msgs/msg/Image` from CDR (`step * height` checked against the data).
pub fn image_from_cdr(bytes: &[u8]) -> Result<Image> {
    const NAME: &str = "sensor_msgs/msg/Image";
    image_from_value(&decode(NAME, &image_schema(), bytes)?, NAME)
}

/// `sensor_msgs/msg/CompressedImage` from CDR (the bytes stay compressed).
pub fn compressed_image_from_cdr(bytes: &[u8]) -> Result<CompressedImage> {
    const NAME: &str = "sensor_msgs/msg/CompressedImage";
    let v = decode(NAME, &compressed_image_schema(), bytes)?;
    Ok(CompressedImage {
        header: header_of(&v),
        format: field(&v, &["format"], NAME, NAME)?.as_str().unwrap_or("").to_string(),
        data: field(&v, &["data"], NAME, NAME)?.as_bytes().unwrap_or(&[]).to_vec(),
    })
}

/// `gazepick_msgs/msg/Gaze` from CDR.
pub fn gaze_from_cdr(bytes: &[u8]) -> Result<Gaze> {
    const NAME: &str = "gazepick_msgs/msg/Gaze";
    let v = decode(NAME, &gaze_schema(), bytes)?;
    Ok(Gaze {
        header: header_of(&v),
        x_px: num(&v, &["x_px"], NAME, NAME)? as f32,
        y_px: num(&v, &["y_px"], NAME, NAME)? as f32,
        worn: num(&v, &["worn"], NAME, NAME)? != 0.0,
    })
}

/// `sensor_msgs/msg/CameraInfo` from CDR, every field (to rewrite it).
pub fn camera_info_from_cdr(bytes: &[u8]) -> Result<CameraInfo> {
    const NAME: &str = "sensor_msgs/msg/CameraInfo";
    let v = decode(NAME, &camera_info_schema(), bytes)?;
    let (header, info) = camera_info_from_value(&v, NAME)?;
    let roi = field(&v, &["roi"], NAME, CAMERA_INFO)?;
    let u = |n: &str| -> Result<u32> { Ok(num(roi, &[n], NAME, "RegionOfInterest")? as u32) };
    Ok(CameraInfo {
        header,
        height: info.height,
        width: info.width,
        distortion_model: info.distortion_model,
        d: info.d,
        k: info.k,
        r: array(&v, "r", NAME)?,
        p: array(&v, "p", NAME)?,
        binning_x: num(&v, &["binning_x"], NAME, NAME)? as u32,
        binning_y: num(&v, &["binning_y"], NAME, NAME)? as u32,
        roi: (
            [u("x_offset")?, u("y_offset")?, u("height")?, u("width")?],
            num(roi, &["do_rectify"], NAME, NAME)? != 0.0,
        ),
    })
}

/// `tf2_msgs/msg/TFMessage` from CDR, as written (quaternions not normalised).
pub fn tf_message_from_cdr(bytes: &[u8]) -> Result<TfMessage> {
    const NAME: &str = "tf2_msgs/msg/TFMessage";
    let v = decode(NAME, &tf_message_schema(), bytes)?;
    let list = field(&v, &["transforms"], NAME, NAME)?.as_array().unwrap_or(&[]);
    let xyzw = |v: Option<&Value>, names: &[&str]| -> Vec<f64> {
        names.iter().map(|n| v.and_then(|v| v.get(n)).and_then(Value::as_f64).unwrap_or(f64::NAN)).collect()
    };
    let transforms = list
        .iter()
        .map(|t| {
            let tr = t.get("transform");
            let p = xyzw(tr.and_then(|t| t.get("translation")), &["x", "y", "z"]);
            let q = xyzw(tr.and_then(|t| t.get("rotation")), &["x", "y", "z", "w"]);
            TransformStamped {
                header: header_of(t),
                child_frame_id: t.get("child_frame_id").and_then(Value::as_str).unwrap_or("").to_string(),
                translation: [p[0], p[1], p[2]],
                rotation: [q[0], q[1], q[2], q[3]],
            }
        })
        .collect();
    Ok(TfMessage { transforms })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ros2::{Header, Time};

    fn header() -> Header {
        Header { stamp: Time::from_ns(1_700_000_000_123_456_789), frame_id: "xtion_rgb_optical_frame".into() }
    }

    #[test]
    fn our_messages_round_trip_through_their_schemas() -> Result<()> {
        let img = Image {
            header: header(),
            height: 2,
            width: 3,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 6,
            data: (0..12).collect(),
        };
        assert_eq!(image_from_cdr(&img.encode())?, img);
        let info = CameraInfo {
            header: header(),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.2, 0.0, 0.0, 0.01],
            k: [543.0, 0.0, 317.1, 0.0, 543.5, 255.9, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [543.0, 0.0, 317.1, 0.0, 0.0, 543.5, 255.9, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 1,
            binning_y: 2,
            roi: ([3, 4, 5, 6], true),
        };
        assert_eq!(camera_info_from_cdr(&info.encode())?, info);
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: Header { stamp: Time::default(), frame_id: "base_link".into() },
                child_frame_id: "xtion_rgb_optical_frame".into(),
                translation: [0.1, 0.0, 1.2],
                rotation: [0.5, -0.5, 0.5, -0.5],
            }],
        };
        assert_eq!(tf_message_from_cdr(&tf.encode())?, tf);
        let gaze = Gaze { header: header(), x_px: 512.25, y_px: f32::NAN, worn: true };
        let back = gaze_from_cdr(&gaze.encode())?;
        assert_eq!((back.header, back.x_px, back.y_px.is_nan(), back.worn), (gaze.header, 512.25, true, true));
        let jpeg = CompressedImage { header: header(), format: "jpeg".into(), data: vec![0xff, 0xd8, 1, 2] };
        assert_eq!(compressed_image_from_cdr(&jpeg.encode())?, jpeg);
        assert_eq!(Time::from_ns(-1).to_ns(), -1);
        Ok(())
    }

    #[test]
    fn truncated_and_lying_messages_are_errors() {
        let img = Image {
            header: header(),
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            step: 6,
            data: vec![0; 12],
            ..Default::default()
        };
        let bytes = img.encode();
        for cut in [0, 3, 5, 20, bytes.len() - 1] {
            assert!(image_from_cdr(&bytes[..cut]).is_err(), "cut at {cut} decoded");
        }
        // step * height larger than the data.
        let lying = Image { step: 100, ..img.clone() };
        let msg = image_from_cdr(&lying.encode()).map(|_| ()).map_err(|e| e.to_string());
        assert!(msg.as_ref().is_err_and(|m| m.contains("data") && m.contains("100")), "{msg:?}");
        // A sequence count far beyond the message.
        let mut tf = TfMessage::default().encode();
        tf[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(tf_message_from_cdr(&tf).is_err());
        // Big-endian encapsulation.
        let mut be = bytes.clone();
        be[1] = 0;
        let e = image_from_cdr(&be).map_err(|e| e.to_string());
        assert!(e.as_ref().is_err_and(|m| m.contains("big-endian")), "{e:?}");
    }
}
