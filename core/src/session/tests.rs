//! The session's tests: both arrival orders, replacing estimates, waiting triggers, masks.

use super::*;
use crate::base::image::RgbImage;
use crate::matching::confidence::{ConfidenceMode, ConfidenceModel};
use crate::matching::embed::ColourTexture;
use glam::DVec3;

fn solid(w: u32, h: u32, rgb: [u8; 3]) -> RgbImage {
    RgbImage::new(w, h, (0..w * h).flat_map(|_| rgb).collect()).expect("image")
}

fn object(id: usize) -> ObjectEstimate {
    ObjectEstimate {
        id,
        superquadric: Superquadric::upright([0.03, 0.03, 0.05], [0.5, 0.5], DVec3::new(0.8, id as f64 * 0.1, 0.8), 0.0),
        superquadric_in_plane: Superquadric::upright([0.03, 0.03, 0.05], [0.5, 0.5], DVec3::ZERO, 0.0),
        yaw_rad: 0.0,
        height_m: 0.1,
        points: 100,
        indices: Vec::new(),
        rms_m: 0.001,
        iterations: 5,
        supported_by: None,
    }
}

fn crop(id: usize, rgb: [u8; 3]) -> RobotCrop {
    let img = solid(30, 40, rgb);
    RobotCrop {
        id,
        crop_box_px: BoxPx { u0: 0, v0: 0, u1: 30, v1: 40 },
        plain: img.clone(),
        masked: img,
        mask: vec![true; 1200],
    }
}

fn trigger(id: u32) -> TriggerEvent {
    TriggerEvent { id, stamp_ns: 1_000_000_000 * i64::from(id), fixation_start_ns: 0, x_px: 0.0, y_px: 0.0 }
}

fn glasses(rgb: [u8; 3]) -> GlassesCrop {
    GlassesCrop {
        stamp_ns: 0,
        gaze_px: [96.0, 96.0],
        box_px: BoxPx { u0: 0, v0: 0, u1: 64, v1: 64 },
        image: solid(64, 64, rgb),
    }
}

const RED: [u8; 3] = [200, 30, 30];
const BLUE: [u8; 3] = [30, 40, 200];
const GREEN: [u8; 3] = [30, 180, 40];

#[test]
fn estimate_first_then_trigger() {
    let e = ColourTexture::default();
    let mut s = Session::new(&e, IdentifyOptions::default(), CropVariant::Masked);
    let objects = [object(0), object(1), object(2)];
    let answers = s.add_estimate(5, &objects, &[crop(0, RED), crop(1, BLUE), crop(2, GREEN)], None).expect("estimate");
    assert!(answers.is_empty());
    let a = s.add_trigger(trigger(1), &[glasses(BLUE), glasses([35, 45, 190])]).expect("trigger").expect("answer");
    assert_eq!(a.chosen(), Some(1));
    assert!(!a.waited_for_estimate);
    assert_eq!(a.glasses_crops, 2);
    assert_eq!(a.object.as_ref().map(|o| o.superquadric.center_m), Some(objects[1].superquadric.center_m));
}

/// A glasses frame of a brown table seen from a known pose, with a disc of each object's
/// colour where its centre projects; two objects are look-alikes (both red).
#[test]
fn localizing_the_glasses_tells_look_alikes_apart_by_where_the_gaze_is() {
    const TABLE: [u8; 3] = [150, 100, 60];
    let e = ColourTexture::default();
    let camera = CameraModel::pupil_invisible();
    let eye = DVec3::new(-0.1, 0.9, 1.55);
    let forward = (DVec3::new(0.6, 0.1, 0.8) - eye).normalize();
    let right = forward.cross(DVec3::Z).normalize();
    let pose = glam::DAffine3::from_mat3_translation(glam::DMat3::from_cols(right, forward.cross(right), forward), eye);
    let centres = [
        DVec3::new(0.5, 0.0, 0.8),
        DVec3::new(0.7, 0.2, 0.82),
        DVec3::new(0.55, 0.3, 0.78),
        DVec3::new(0.8, -0.1, 0.85),
    ];
    let colours = [RED, BLUE, GREEN, RED];
    let inv = pose.inverse();
    let px: Vec<glam::DVec2> =
        centres.iter().map(|c| camera.project(inv.transform_point3(*c)).expect("in view")).collect();
    let (w, h) = (camera.width_px, camera.height_px);
    let frame = RgbImage::new(
        w,
        h,
        (0..w * h)
            .flat_map(|i| {
                let p = glam::DVec2::new(f64::from(i % w), f64::from(i / w));
                px.iter().position(|q| q.distance(p) < 24.0).map_or(TABLE, |k| colours[k])
            })
            .collect(),
    )
    .expect("frame");
    let objects: Vec<ObjectEstimate> = centres
        .iter()
        .enumerate()
        .map(|(k, c)| ObjectEstimate {
            superquadric: Superquadric::upright([0.03, 0.03, 0.05], [0.5, 0.5], *c, 0.0),
            ..object(k)
        })
        .collect();
    let crops: Vec<RobotCrop> = colours.iter().enumerate().map(|(k, c)| crop(k, *c)).collect();
    let robot = RgbImage::new(
        40,
        10,
        (0..400).flat_map(|i| if i % 40 < 20 { TABLE } else { [RED, BLUE, GREEN, RED][(i % 40 - 20) / 5] }).collect(),
    )
    .expect("robot");
    let model = TableColourModel::learn(&robot, |i| Some(i % 40 < 20)).expect("model");
    // The wearer looks at the second red object (3).
    let gaze = px[3];
    let crop_box = crate::glasses::crop::glasses_crop_box(w, h, gaze, 192).expect("crop box");
    let g = GlassesCrop {
        stamp_ns: 0,
        gaze_px: [gaze.x as f32, gaze.y as f32],
        box_px: crop_box,
        image: frame.cut(crop_box, |_, _| true),
    };
    let scene = TriggerScene {
        frame: frame.clone(),
        frame_stamp_ns: 0,
        gaze_px: gaze.to_array(),
        gravity_in_camera: pose.matrix3.transpose() * DVec3::NEG_Z,
        camera,
    };
    // Appearance alone cannot tell 0 from 3.
    let mut plain = Session::new(&e, IdentifyOptions::default(), CropVariant::Masked);
    plain.add_estimate(1, &objects, &crops, Some(model.clone())).expect("estimate");
    let a = plain.add_trigger_in_scene(trigger(1), std::slice::from_ref(&g), Some(scene.clone())).expect("a");
    let a = a.expect("answer");
    assert!(a.localized.is_none(), "a session without localisation ignores the frame");
    assert!(a.chosen().is_none(), "the look-alikes tie: {:?}", a.outcome);
    // With it, the trigger waits for the estimate (keeping its frame) and gets object 3.
    let mut s =
        Session::new(&e, IdentifyOptions::default(), CropVariant::Masked).with_localize(LocateOptions::default());
    assert!(s
        .add_trigger_in_scene(trigger(2), std::slice::from_ref(&g), Some(scene.clone()))
        .expect("trigger")
        .is_none());
    let answers = s.add_estimate(1, &objects, &crops, Some(model.clone())).expect("estimate");
    let l = answers[0].localized.as_ref().expect("localised");
    let found = l.pose.as_ref().expect("pose");
    assert!(DVec3::from(found.position_m).distance(eye) < 0.02, "{found:?}");
    assert_eq!(l.gaze.len(), 4);
    let d = |k: usize| l.gaze[k].map(|g| g.distance_px);
    assert!(d(3).is_some_and(|d| d < 1.0) && d(0).is_some_and(|d| d > 30.0), "{l:?}");
    assert_eq!(answers[0].chosen(), Some(3), "{:?}", answers[0].outcome);

    // Pick or ask, and what the learned offset takes from each: the wearer's gaze 20 px right of
    // the object. A model that is always sure picks and learns that residual (against the
    // object's blob); one that never is asks with the best two and learns nothing.
    let shifted = TriggerScene { gaze_px: [gaze.x + 20.0, gaze.y], ..scene };
    let judged = |bias: f64| {
        let m = ConfidenceModel {
            embedder: e.name().into(),
            mode: ConfidenceMode::Localized,
            features: crate::matching::confidence::FEATURES.iter().map(|f| f.to_string()).collect(),
            weights: vec![0.0; 6],
            bias,
            threshold: 0.5,
            fitted_on: "test".into(),
        };
        let mut s = Session::new(&e, IdentifyOptions::default(), CropVariant::Masked)
            .with_localize(LocateOptions::default())
            .with_confidence(Some(m))
            .with_gaze_offset(GazeOffset::new([0.0, 0.0], Default::default()));
        s.add_estimate(1, &objects, &crops, Some(model.clone())).expect("estimate");
        let a = s.add_trigger_in_scene(trigger(3), std::slice::from_ref(&g), Some(shifted.clone())).expect("a");
        (a.expect("answer"), s.gaze_offset().expect("learning").state())
    };
    let (sure, learned) = judged(10.0);
    assert_eq!(sure.action, Action::Pick { id: 3 });
    assert!(sure.probability.is_some_and(|p| p > 0.99) && sure.offset_learned && learned.picks == 1);
    // 20 px on Invisible is ~1.5 degrees right; the prior (one pick's weight, forgotten to 0.95)
    // halves it.
    assert!(
        learned.offset_deg[0] > 0.5 && learned.offset_deg[0] < 1.0 && learned.offset_deg[1].abs() < 0.3,
        "{learned:?}"
    );
    let (unsure, nothing) = judged(-10.0);
    assert!(matches!(&unsure.action, Action::Ask { candidates } if candidates.len() == 2 && candidates[0] == 3));
    assert!(!unsure.offset_learned && nothing.picks == 0 && nothing.offset_deg == [0.0, 0.0]);
}

#[test]
fn trigger_first_waits_for_the_estimate() {
    let e = ColourTexture::default();
    let mut s = Session::new(&e, IdentifyOptions::default(), CropVariant::Plain);
    assert!(s.add_trigger(trigger(1), &[glasses(GREEN)]).expect("t1").is_none());
    assert!(s.add_trigger(trigger(2), &[glasses(RED)]).expect("t2").is_none());
    assert_eq!(s.pending(), 2);
    let answers = s
        .add_estimate(7, &[object(0), object(1), object(2)], &[crop(0, RED), crop(1, BLUE), crop(2, GREEN)], None)
        .expect("estimate");
    assert_eq!(
        answers.iter().map(|a| (a.trigger.id, a.chosen())).collect::<Vec<_>>(),
        vec![(1, Some(2)), (2, Some(0))]
    );
    assert!(answers.iter().all(|a| a.waited_for_estimate && a.estimate_stamp_ns == 7));
    assert_eq!(s.pending(), 0);
}

#[test]
fn the_table_colour_model_masks_the_glasses_background() {
    let e = ColourTexture::default();
    // Robot image: a wood-brown table, a red and a blue object.
    const TABLE: [u8; 3] = [150, 100, 60];
    let robot = RgbImage::new(
        60,
        20,
        (0..60 * 20)
            .flat_map(|i| match i % 60 {
                0..=19 => TABLE,
                20..=39 => RED,
                _ => BLUE,
            })
            .collect(),
    )
    .expect("robot");
    let model = TableColourModel::learn(&robot, |i| Some(i % 60 < 20)).expect("model");
    // The gaze lands on a small red object on a large table patch the same hue as nothing.
    let glasses_img = RgbImage::new(
        64,
        64,
        (0..64 * 64)
            .flat_map(|i| {
                let (u, v) = (i % 64, i / 64);
                if (22..42).contains(&u) && (22..42).contains(&v) {
                    RED
                } else {
                    TABLE
                }
            })
            .collect(),
    )
    .expect("glasses");
    let g = GlassesCrop { image: glasses_img, ..glasses(RED) };
    let objects = [object(0), object(1)];
    let crops = [crop(0, RED), crop(1, BLUE)];
    let mut with = Session::new(&e, IdentifyOptions::default(), CropVariant::Masked);
    with.add_estimate(1, &objects, &crops, Some(model)).expect("estimate");
    let a = with.add_trigger(trigger(1), std::slice::from_ref(&g)).expect("trigger").expect("answer");
    let Outcome::Identified(id) = &a.outcome else { panic!("identified") };
    assert_eq!(id.best.id, 0);
    assert!(id.best.distance < 0.05, "masked distance {}", id.best.distance);
    let mut without = Session::new(&e, IdentifyOptions::default(), CropVariant::Masked);
    without.add_estimate(1, &objects, &crops, None).expect("estimate");
    let b = without.add_trigger(trigger(1), &[g]).expect("trigger").expect("answer");
    let Outcome::Identified(jd) = &b.outcome else { panic!("identified") };
    assert!(jd.best.distance > 4.0 * id.best.distance, "unmasked {} vs masked {}", jd.best.distance, id.best.distance);
}

#[test]
fn zero_objects_and_empty_crops() {
    let e = ColourTexture::default();
    let mut s = Session::new(&e, IdentifyOptions::default(), CropVariant::Masked);
    s.add_estimate(1, &[], &[], None).expect("empty estimate");
    let a = s.add_trigger(trigger(1), &[glasses(RED)]).expect("trigger").expect("answer");
    assert_eq!(a.outcome, Outcome::NoObjects);
    let empty = GlassesCrop { image: RgbImage::new(0, 0, Vec::new()).expect("img"), ..glasses(RED) };
    assert!(matches!(s.add_trigger(trigger(2), &[empty]), Err(Error::EmptyCrop { .. })));
    assert!(s.add_trigger(trigger(3), &[]).is_err());
}
