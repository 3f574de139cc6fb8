//! Localising the glasses against the robot's objects (ours, beyond the paper), so the gaze ray
//! can be cast into the robot's superquadrics.
//!
//! Appearance alone cannot tell two look-alikes apart (two cereal boxes seen from their narrow
//! side are the same picture), and a gaze a few degrees off lands on the table beside the object.
//! Both are questions of *where*, which the robot knows: it has every object's 3D centre. The
//! glasses see several of those objects at once, and the IMU gives gravity in the scene camera's
//! frame. With gravity known the glasses' pose has four unknowns (yaw and the 3D position), so two
//! objects seen in the frame fix it ([`solve_two`], closed form) and the others check it.
//!
//! [`localize`] is a RANSAC over such pairs: object blobs in the glasses frame ([`find_blobs`],
//! the robot's table-colour model says what is not table), each with appearance distances to the
//! robot's objects; every pair of blobs with every pair of its best-matching objects gives a pose;
//! a pose scores the appearance agreement of the blobs that the robot's objects project onto; the
//! best is refined (Gauss-Newton on the reprojection error). [`gaze_geometry`] then measures, per
//! object, how far the gaze is from the superquadric's projected outline.
//!
//! Frames: `base` is z up (REP-103); the glasses' scene camera is an optical frame. Gravity is
//! given as the unit "down" vector in the camera frame (an IMU's accelerometer at rest, or the
//! rotation part of a tracked head pose).

mod blobs;
mod pose;
mod silhouettes;

pub use blobs::{find_blobs, find_blobs_with_map, object_mask, Blob, BlobMap, BlobOptions, CellMask};
pub use pose::{levelling, localize, localize_ranked, solve_two, GlassesPose, Landmark, LocalizeOptions};
pub use silhouettes::{gaze_geometry, silhouette_fit, GazeGeometry, SilhouetteFit};

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::image::RgbImage;
use crate::matching::embed::{squared_distance, CropView, Embedder, Embedding};
use crate::robot::background::TableColourModel;
use crate::robot::superquadric::Superquadric;
use crate::Result;

/// Options of [`locate_gaze`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocateOptions {
    /// Blobs of the glasses frame.
    pub blobs: BlobOptions,
    /// The RANSAC.
    pub localize: LocalizeOptions,
    /// Side of the crop around each blob, px (the glasses crop's side: what the network knows).
    pub crop_side_px: u32,
    /// The geometric term: an object's distance gets `weight * (min(d, cap_px) / scale_px)^2`
    /// added, `d` being the gaze's distance to the object's visible part ([`gaze_geometry`]).
    pub weight: f32,
    /// Distances above this count as this, px.
    pub cap_px: f32,
    /// Scale of the term, px.
    pub scale_px: f32,
    /// Choose the pose among the RANSAC's best hypotheses by how their objects' outlines cover
    /// the frame (`None`: the best by appearance agreement, checked by its matches alone).
    pub silhouette: Option<SilhouetteChoice>,
    /// Report this many of the RANSAC's best hypotheses, each with its [`SilhouetteFit`] and
    /// gaze geometry, in [`Located::alternatives`] (0: none; diagnostics and tuning).
    pub alternatives: usize,
    /// Localise in the fixation's last frame this long before the dwell completes, ms
    /// ([`crate::glasses::frames::locate_bound_ns`]; 0: the trigger frame): time to find and
    /// embed its blobs while the dwell runs.
    pub frame_lead_ms: f64,
}

/// [`LocateOptions::frame_lead_ms`]'s default: on one core a frame's blobs take ~45 ms to find
/// and embed and the dwell's last three frames (the gaze crops) ~15 ms each; 150 ms before the
/// dwell completes leaves room for both (docs/BENCHMARKS.md, "Trigger latency with
/// localisation").
pub const DEFAULT_FRAME_LEAD_MS: f64 = 150.0;

impl Default for LocateOptions {
    /// Weight, cap and scale chosen on seeds 5000 and 6000 of occlusion200's spec, not on its
    /// own scenes (docs/BENCHMARKS.md, "Localising the glasses"): an object 30 px (2.3 degrees
    /// on Pupil Invisible) or more from the gaze pays 0.2, two-thirds of the network's
    /// same/different threshold; a look-alike tie is broken, a clear appearance match is not.
    fn default() -> Self {
        Self {
            blobs: BlobOptions::default(),
            localize: LocalizeOptions::default(),
            crop_side_px: crate::glasses::crop::GLASSES_CROP_PX,
            weight: 0.2,
            cap_px: 30.0,
            scale_px: 30.0,
            silhouette: Some(SilhouetteChoice::default()),
            alternatives: 0,
            frame_lead_ms: DEFAULT_FRAME_LEAD_MS,
        }
    }
}

/// How [`locate_gaze`] chooses the glasses' pose among the RANSAC's best hypotheses
/// ([`localize_ranked`]) by their [`SilhouetteFit`]: the centroids the RANSAC fits say little
/// about where a box is when only its lid is seen, the whole outlines do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilhouetteChoice {
    /// The best this many hypotheses by appearance agreement are considered.
    pub hypotheses: usize,
    /// A hypothesis ranks by its agreement score plus this times its silhouette F1.
    pub weight: f64,
    /// A hypothesis that explains fewer blobs than [`LocalizeOptions::min_inliers`] but two
    /// (which [`solve_two`] fits exactly, so they check nothing) is admitted at this F1.
    pub two_blob_f1: f64,
}

impl Default for SilhouetteChoice {
    /// Chosen on seeds 5000 / 6000 / 7000 of occlusion200's spec (docs/BENCHMARKS.md, "Choosing
    /// the pose by its silhouettes"). Of hypotheses with an F1 of 0.7 or more 90 % are within
    /// 0.15 m of the true eye, of those under 0.4 2 %.
    fn default() -> Self {
        Self { hypotheses: 3, weight: 2.0, two_blob_f1: 0.5 }
    }
}

impl SilhouetteChoice {
    /// The chosen one of `ranked` (best first) with their `fits`: index, or `None` when none is
    /// admitted.
    pub fn choose(&self, ranked: &[GlassesPose], fits: &[SilhouetteFit], min_inliers: usize) -> Option<usize> {
        ranked
            .iter()
            .zip(fits)
            .enumerate()
            .take(self.hypotheses.max(1))
            .filter(|(_, (p, f))| p.matches.len() >= min_inliers || (p.matches.len() >= 2 && f.f1 >= self.two_blob_f1))
            .max_by(|a, b| {
                let key = |(p, f): (&GlassesPose, &SilhouetteFit)| p.score + self.weight * f.f1;
                // Of equal keys the earlier (better by agreement) one.
                key(a.1).total_cmp(&key(b.1)).then(b.0.cmp(&a.0))
            })
            .map(|(i, _)| i)
    }
}

impl LocateOptions {
    /// The geometric penalty of an object whose visible part is as `gaze` says (`None`: not
    /// seen, the cap).
    pub fn penalty(&self, gaze: Option<&GazeGeometry>) -> f32 {
        let d = gaze.map_or(self.cap_px, |g| (g.distance_px as f32).min(self.cap_px));
        self.weight * (d / self.scale_px.max(1e-6)).powi(2)
    }
}

/// What the glasses saw at a trigger, for [`locate_gaze`].
#[derive(Debug, Clone, Copy)]
pub struct GazeScene<'a> {
    /// The whole scene-camera frame at the trigger.
    pub frame: &'a RgbImage,
    /// The gaze in it, px.
    pub gaze_px: DVec2,
    /// Gravity in the scene camera's frame (unit, down).
    pub gravity_in_camera: DVec3,
    /// The scene camera.
    pub camera: &'a CameraModel,
}

/// What [`locate_gaze`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Located {
    /// Object blobs in the frame.
    pub blobs: usize,
    /// The glasses' pose, when found.
    pub pose: Option<GlassesPose>,
    /// Per object (input order), how the gaze relates to its visible part (`None`: no pose, or
    /// the object is out of view or hidden).
    pub gaze: Vec<Option<GazeGeometry>>,
    /// Per object (input order), the centroid of the frame's blob the pose matched to it, px
    /// (`None`: no pose, or no blob matched): where the object is in the image, measured.
    pub blob_px: Vec<Option<[f64; 2]>>,
    /// The RANSAC's best hypotheses ([`LocateOptions::alternatives`]; best first, whatever their
    /// matches).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub alternatives: Vec<Alternative>,
}

/// One of the RANSAC's hypotheses, with how it explains the frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alternative {
    /// The pose and its matches.
    pub pose: GlassesPose,
    /// How the objects' outlines cover the frame's objects from it.
    pub fit: SilhouetteFit,
    /// The gaze's geometry from it, per object (as [`Located::gaze`]).
    pub gaze: Vec<Option<GazeGeometry>>,
}

/// What [`locate_gaze`] reads off a glasses frame alone, before the gaze or the robot's objects
/// come in: its object blobs (those a glasses crop can be cut around), the cells they were found
/// on, and each blob's embedding. A pipeline computes it for a fixation's frame while the dwell
/// runs ([`FrameBlobs::of`]) and answers the trigger from it ([`locate_in_blobs`]).
#[derive(Debug, Clone)]
pub struct FrameBlobs {
    /// The blobs, each with an embedding.
    pub blobs: Vec<Blob>,
    /// Where [`find_blobs_with_map`] found them.
    pub map: BlobMap,
    /// One per blob.
    pub embeddings: Vec<Embedding>,
}

impl FrameBlobs {
    /// The blobs of `frame`, each cropped like a glasses crop (`opts.crop_side_px`) and embedded;
    /// `mask` is the table-colour model blobs are found (and, for embedders that honour masks,
    /// crops masked) with. Errors only when the embedder fails.
    pub fn of(
        frame: &RgbImage,
        embedder: &dyn Embedder,
        mask: Option<&TableColourModel>,
        opts: &LocateOptions,
    ) -> Result<Self> {
        let (blobs, map) = find_blobs_with_map(frame, mask, &opts.blobs);
        let mut kept = Vec::with_capacity(blobs.len());
        let mut crops = Vec::with_capacity(blobs.len());
        for b in &blobs {
            let c = DVec2::from(b.centroid_px);
            if let Ok(bx) =
                crate::glasses::crop::glasses_crop_box(frame.width_px, frame.height_px, c, opts.crop_side_px)
            {
                kept.push(*b);
                crops.push(frame.cut(bx, |_, _| true));
            }
        }
        let masks: Vec<Option<Vec<bool>>> =
            crops.iter().map(|c| mask.map(|m| m.foreground(c, crate::robot::background::MIN_FOREGROUND))).collect();
        let views: Vec<CropView<'_>> =
            crops.iter().zip(&masks).map(|(image, m)| CropView { image, mask: m.as_deref() }).collect();
        let embeddings = if views.is_empty() { Vec::new() } else { embedder.embed_all(&views)? };
        Ok(Self { blobs: kept, map, embeddings })
    }
}

/// Where the gaze is among the robot's objects: blobs of the glasses frame, each cropped like a
/// glasses crop and embedded ([`FrameBlobs::of`]), then [`locate_in_blobs`]. Errors only when the
/// embedder fails.
pub fn locate_gaze(
    scene: &GazeScene<'_>,
    objects: &[(Superquadric, &Embedding)],
    embedder: &dyn Embedder,
    mask: Option<&TableColourModel>,
    opts: &LocateOptions,
) -> Result<Located> {
    let blobs = FrameBlobs::of(scene.frame, embedder, mask, opts)?;
    Ok(locate_in_blobs(&blobs, scene, objects, opts))
}

/// [`locate_gaze`] from the frame's blobs in hand: the blobs matched by appearance to the robot's
/// objects (`objects`: superquadric in `base` and the cached robot embedding); the glasses' pose
/// from those matches and gravity ([`localize_ranked`], chosen among its best by
/// [`LocateOptions::silhouette`]); the gaze's distance to each object's visible part
/// ([`gaze_geometry`]). `scene.frame` is not read again.
pub fn locate_in_blobs(
    frame_blobs: &FrameBlobs,
    scene: &GazeScene<'_>,
    objects: &[(Superquadric, &Embedding)],
    opts: &LocateOptions,
) -> Located {
    let FrameBlobs { blobs: kept, map, embeddings } = frame_blobs;
    let distances: Vec<Vec<f32>> =
        embeddings.iter().map(|g| objects.iter().map(|(_, r)| squared_distance(g, r)).collect()).collect();
    let landmarks: Vec<Landmark> = objects.iter().map(|(q, _)| Landmark::of(q)).collect();
    let quadrics: Vec<Superquadric> = objects.iter().map(|(q, _)| *q).collect();
    let gaze_of = |pose: &GlassesPose| {
        let mut gaze = vec![None; objects.len()];
        for g in gaze_geometry(scene.camera, &pose.base_from_camera, scene.gaze_px, &quadrics) {
            let object = g.object;
            gaze[object] = Some(g);
        }
        gaze
    };
    let considered = opts.silhouette.map_or(1, |c| c.hypotheses.max(1));
    let ranked = localize_ranked(
        scene.camera,
        scene.gravity_in_camera,
        kept,
        &distances,
        &landmarks,
        &opts.localize,
        opts.alternatives.max(considered),
    );
    let fits: Vec<SilhouetteFit> = if opts.silhouette.is_some() || opts.alternatives > 0 {
        ranked.iter().map(|p| silhouette_fit(scene.camera, &p.base_from_camera, &quadrics, map)).collect()
    } else {
        Vec::new()
    };
    let min_inliers = opts.localize.min_inliers;
    let chosen = match &opts.silhouette {
        Some(c) => c.choose(&ranked, &fits, min_inliers),
        None => ranked.first().filter(|p| p.matches.len() >= min_inliers).map(|_| 0),
    };
    let pose = chosen.map(|i| ranked[i].clone());
    let gaze = pose.as_ref().map_or_else(|| vec![None; objects.len()], gaze_of);
    let alternatives = ranked
        .iter()
        .zip(&fits)
        .take(opts.alternatives)
        .enumerate()
        .map(|(i, (p, f))| Alternative {
            fit: *f,
            gaze: if chosen == Some(i) { gaze.clone() } else { gaze_of(p) },
            pose: p.clone(),
        })
        .collect();
    let mut blob_px = vec![None; objects.len()];
    for &(b, o) in pose.iter().flat_map(|p| &p.matches) {
        if let (Some(slot), Some(blob)) = (blob_px.get_mut(o), kept.get(b)) {
            *slot = Some(blob.centroid_px);
        }
    }
    Located { blobs: kept.len(), pose, gaze, blob_px, alternatives }
}

#[cfg(test)]
mod tests {
    use super::blobs::*;
    use super::pose::*;
    use super::silhouettes::*;
    use super::*;
    use glam::{DAffine3, DMat3};

    fn camera() -> CameraModel {
        CameraModel::pupil_invisible()
    }

    /// A wearer standing 0.8 m from a table centre at 0.75 m, eyes at 1.55 m, looking down at it.
    fn truth() -> DAffine3 {
        let eye = DVec3::new(-0.1, 0.9, 1.55);
        let target = DVec3::new(0.6, 0.1, 0.8);
        let forward = (target - eye).normalize();
        let right = forward.cross(DVec3::Z).normalize();
        let down = forward.cross(right);
        // A little roll, as a head has.
        let (s, c) = (0.05f64.sin(), 0.05f64.cos());
        let (right, down) = (right * c + down * s, down * c - right * s);
        DAffine3::from_mat3_translation(DMat3::from_cols(right, down, forward), eye)
    }

    fn objects() -> Vec<Landmark> {
        centres().into_iter().map(|c| Landmark { center_m: c, radius_m: 0.04 }).collect()
    }

    fn centres() -> Vec<DVec3> {
        vec![
            DVec3::new(0.5, 0.0, 0.8),
            DVec3::new(0.7, 0.2, 0.82),
            DVec3::new(0.55, 0.3, 0.78),
            DVec3::new(0.8, -0.1, 0.85),
            DVec3::new(0.65, 0.05, 0.79),
        ]
    }

    fn gravity(pose: &DAffine3) -> DVec3 {
        pose.matrix3.transpose() * DVec3::NEG_Z
    }

    fn blob_at(p: DVec2) -> Blob {
        Blob { centroid_px: p.to_array(), area_px: 2000, box_px: [0, 0, 1, 1] }
    }

    #[test]
    fn two_points_give_the_true_pose_among_the_solutions() {
        let pose = truth();
        let level = levelling(gravity(&pose)).expect("test value");
        let inv = pose.inverse();
        let obj = centres();
        let ray = |p: DVec3| (level * inv.transform_point3(p)).normalize();
        let sols = solve_two([ray(obj[0]), ray(obj[1])], [obj[0], obj[1]]);
        assert!(!sols.is_empty());
        let best = sols.iter().map(|(t, _)| t.distance(pose.translation)).fold(f64::INFINITY, f64::min);
        assert!(best < 1e-9, "position error {best} m over {sols:?}");
        let (t, psi) = sols
            .iter()
            .min_by(|a, b| a.0.distance(pose.translation).total_cmp(&b.0.distance(pose.translation)))
            .expect("test value");
        let rebuilt = pose_from(*psi, &level, *t);
        assert!(rebuilt.matrix3.abs_diff_eq(pose.matrix3, 1e-9));
    }

    #[test]
    fn localize_finds_the_pose_through_outliers_and_look_alike_confusion() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let obj = objects();
        // Blobs at the projections (with a few px of centroid bias), plus two clutter blobs.
        let mut blobs: Vec<Blob> = obj
            .iter()
            .enumerate()
            .map(|(k, p)| {
                blob_at(
                    cam.project(inv.transform_point3(p.center_m)).expect("test value")
                        + DVec2::new(3.0 * k as f64, -4.0),
                )
            })
            .collect();
        blobs.push(blob_at(DVec2::new(100.0, 120.0)));
        blobs.push(blob_at(DVec2::new(900.0, 950.0)));
        // Appearance: blob k looks like object k, except 0 and 1 are look-alikes (both equally
        // close to both), and the clutter looks a little like object 3.
        let mut d = vec![vec![1.0f32; obj.len()]; blobs.len()];
        for (k, row) in d.iter_mut().enumerate().take(obj.len()) {
            row[k] = 0.1;
        }
        d[0][1] = 0.1;
        d[1][0] = 0.1;
        d[5][3] = 0.4;
        d[6][3] = 0.4;
        let found = localize(&cam, gravity(&pose), &blobs, &d, &obj, &LocalizeOptions::default()).expect("test value");
        let err = DVec3::from(found.position_m).distance(pose.translation);
        assert!(err < 0.02, "position off by {err} m");
        let mut m = found.matches.clone();
        m.sort_unstable();
        assert_eq!(m, vec![(0, 0), (1, 1), (2, 2), (3, 3), (4, 4)]);
        assert!(found.rms_px < 6.0, "{}", found.rms_px);
    }

    fn boxes() -> Vec<Superquadric> {
        centres()
            .into_iter()
            .map(|c| Superquadric {
                size_m: [0.04, 0.03, 0.06],
                shape: [0.2, 0.2],
                center_m: c,
                rotation: glam::DQuat::from_rotation_z(0.3),
            })
            .collect()
    }

    /// The map of a frame whose objects are exactly `objects` seen from `pose`.
    fn map_of(cam: &CameraModel, pose: &DAffine3, objects: &[Superquadric], step: u32) -> BlobMap {
        let (w, h) = (cam.width_px.div_ceil(step) as usize, cam.height_px.div_ceil(step) as usize);
        let mut cells = vec![false; w * h];
        let inv = pose.inverse();
        for sq in objects {
            let hull: Vec<DVec2> = crate::robot::project::silhouette_outline(sq, cam, &inv, 8)
                .iter()
                .map(|p| *p / f64::from(step))
                .collect();
            fill_convex(&hull, w, h, &mut cells);
        }
        BlobMap { mask: cells.clone(), blob_cells: cells, width: w as u32, height: h as u32, step }
    }

    #[test]
    fn a_convex_fill_covers_the_cells_inside_and_no_others() {
        let (w, h) = (20, 10);
        let mut cells = vec![false; w * h];
        // A diamond around (10, 5) with half-diagonals 4 (x) and 3 (y), one corner off the grid.
        let hull = [DVec2::new(14.0, 5.0), DVec2::new(10.0, 8.0), DVec2::new(6.0, 5.0), DVec2::new(10.0, 2.0)];
        fill_convex(&hull, w, h, &mut cells);
        for v in 0..h {
            for u in 0..w {
                let inside = (u as f64 - 10.0).abs() / 4.0 + (v as f64 - 5.0).abs() / 3.0 <= 1.0 + 1e-9;
                assert_eq!(cells[v * w + u], inside, "cell ({u}, {v})");
            }
        }
        let mut off = vec![false; w * h];
        fill_convex(&[DVec2::new(-5.0, -5.0), DVec2::new(-1.0, -5.0), DVec2::new(-1.0, -1.0)], w, h, &mut off);
        fill_convex(&[DVec2::new(0.0, 0.0), DVec2::new(f64::NAN, 1.0), DVec2::new(1.0, 1.0)], w, h, &mut off);
        assert!(off.iter().all(|c| !c), "a polygon off the grid or with a NaN corner fills nothing");
    }

    #[test]
    fn the_silhouettes_fit_the_true_pose_and_not_a_shifted_one() {
        let cam = camera();
        let pose = truth();
        let sq = boxes();
        let map = map_of(&cam, &pose, &sq, 2);
        let at_truth = silhouette_fit(&cam, &pose, &sq, &map);
        assert!(at_truth.f1 > 0.999, "{at_truth:?}");
        // 6 cm to the side, as the centroid-only search can be when it fits a box's lid.
        let mut moved = pose;
        moved.translation += pose.matrix3.x_axis * 0.06;
        let off = silhouette_fit(&cam, &moved, &sq, &map);
        assert!(off.f1 < 0.8 && off.f1 > 0.0, "{off:?}");
        // Only a part of each object seen (a lid, a label): recall stays full, precision drops.
        let mut partial = map.clone();
        let w = partial.width as usize;
        for (i, c) in partial.mask.iter_mut().enumerate() {
            *c &= (i / w).is_multiple_of(2);
        }
        partial.blob_cells = partial.mask.clone();
        let half = silhouette_fit(&cam, &pose, &sq, &partial);
        assert!((half.recall - 1.0).abs() < 1e-12 && (half.precision - 0.5).abs() < 0.05, "{half:?}");
        assert_eq!(silhouette_fit(&cam, &pose, &sq, &BlobMap::default()), SilhouetteFit::default());
    }

    #[test]
    fn ranked_hypotheses_start_with_localize_and_differ_in_their_matches() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let obj = objects();
        let blobs: Vec<Blob> =
            obj.iter().map(|p| blob_at(cam.project(inv.transform_point3(p.center_m)).expect("test value"))).collect();
        let mut d = vec![vec![1.0f32; obj.len()]; blobs.len()];
        for (k, row) in d.iter_mut().enumerate() {
            row[k] = 0.1;
        }
        let opts = LocalizeOptions::default();
        let best = localize(&cam, gravity(&pose), &blobs, &d, &obj, &opts).expect("test value");
        let ranked = localize_ranked(&cam, gravity(&pose), &blobs, &d, &obj, &opts, 5);
        assert!(ranked.len() > 1 && ranked.len() <= 5, "{}", ranked.len());
        assert_eq!(ranked[0], best);
        let keys: Vec<Vec<(usize, usize)>> = ranked
            .iter()
            .map(|p| {
                let mut m = p.matches.clone();
                m.sort_unstable();
                m
            })
            .collect();
        for (i, a) in keys.iter().enumerate() {
            assert!(keys[i + 1..].iter().all(|b| b != a), "hypothesis {i} repeats");
        }
        assert!(localize_ranked(&cam, DVec3::ZERO, &blobs, &d, &obj, &opts, 5).is_empty());
    }

    #[test]
    fn the_silhouette_choice_weighs_outlines_and_checks_two_blob_poses() {
        let hyp = |score: f64, n: usize| GlassesPose {
            base_from_camera: DAffine3::IDENTITY,
            position_m: [0.0; 3],
            matches: (0..n).map(|k| (k, k)).collect(),
            rms_px: 1.0,
            score,
        };
        let fit = |f1: f64| SilhouetteFit { precision: f1, recall: f1, f1 };
        let c = SilhouetteChoice::default();
        // The outlines outweigh a little agreement: 2.0 + 2 x 0.3 < 1.8 + 2 x 0.7.
        let ranked = [hyp(2.0, 3), hyp(1.8, 3), hyp(1.0, 4)];
        assert_eq!(c.choose(&ranked, &[fit(0.3), fit(0.7), fit(0.9)], 3), Some(1));
        // Only the first `hypotheses` count.
        assert_eq!(c.choose(&ranked, &[fit(0.3), fit(0.3), fit(1.0)], 3), Some(2));
        let none = SilhouetteChoice { hypotheses: 2, ..c };
        assert_eq!(none.choose(&ranked, &[fit(0.3), fit(0.3), fit(1.0)], 3), Some(0));
        // Two blobs check nothing by themselves: admitted only on their outlines.
        let two = [hyp(1.5, 2), hyp(1.2, 2)];
        assert_eq!(c.choose(&two, &[fit(0.45), fit(0.6)], 3), Some(1));
        assert_eq!(c.choose(&two, &[fit(0.45), fit(0.3)], 3), None);
        assert_eq!(c.choose(&[hyp(3.0, 1)], &[fit(1.0)], 3), None, "one blob is no pose");
        assert_eq!(c.choose(&[], &[], 3), None);
    }

    #[test]
    fn localize_refuses_what_it_cannot_check() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let obj = objects();
        let two: Vec<Blob> = obj[..2]
            .iter()
            .map(|p| blob_at(cam.project(inv.transform_point3(p.center_m)).expect("test value")))
            .collect();
        let d = vec![vec![0.1f32; obj.len()]; 2];
        // Two blobs always fit exactly, so nothing checks them.
        assert!(localize(&cam, gravity(&pose), &two, &d, &obj, &LocalizeOptions::default()).is_none());
        // Unusable gravity, mismatched distances.
        let blobs: Vec<Blob> =
            obj.iter().map(|p| blob_at(cam.project(inv.transform_point3(p.center_m)).expect("test value"))).collect();
        let d = vec![vec![0.1f32; obj.len()]; blobs.len()];
        assert!(localize(&cam, DVec3::ZERO, &blobs, &d, &obj, &LocalizeOptions::default()).is_none());
        assert!(localize(&cam, DVec3::new(f64::NAN, 0.0, 1.0), &blobs, &d, &obj, &LocalizeOptions::default()).is_none());
        assert!(localize(&cam, gravity(&pose), &blobs, &d[..3], &obj, &LocalizeOptions::default()).is_none());
    }

    #[test]
    fn gaze_geometry_is_zero_on_the_object_and_grows_off_it() {
        let cam = camera();
        let pose = truth();
        let inv = pose.inverse();
        let sq = Superquadric::upright([0.03, 0.03, 0.05], [0.3, 1.0], DVec3::new(0.6, 0.1, 0.8), 0.0);
        let other = Superquadric::upright([0.03, 0.03, 0.05], [0.3, 1.0], DVec3::new(0.6, 0.3, 0.8), 0.0);
        let on = cam.project(inv.transform_point3(sq.center_m)).expect("test value");
        let g = gaze_geometry(&cam, &pose, on, &[sq, other]);
        assert_eq!(g.len(), 2);
        assert!(g[0].distance_px < 1.0, "{:?}", g[0]);
        assert!(g[1].distance_px > 50.0, "{:?}", g[1]);
        let off = gaze_geometry(&cam, &pose, on + DVec2::new(0.0, -150.0), &[sq]);
        assert!(off[0].distance_px > 50.0 && off[0].distance_px < 150.0, "{:?}", off[0]);
        assert!((g[0].range_m - sq.center_m.distance(pose.translation)).abs() < 1e-9);
        // The visible part's centroid is near the projected centre (the top and side it shows pull
        // it a little), and its spread is of the object's projected size: 3 cm by 5 cm at ~1 m.
        let size_px = 0.05 * cam.fx / g[0].range_m;
        assert!(g[0].centre_distance_px < 0.5 * size_px, "{:?}, size {size_px}", g[0]);
        assert!(g[0].spread_px > 0.2 * size_px && g[0].spread_px < size_px, "{:?}, size {size_px}", g[0]);
        assert!((off[0].centre_distance_px - 150.0).abs() < 0.5 * size_px, "{:?}", off[0]);
        assert!(off[0].centre_distance_px > off[0].distance_px);
    }

    /// A `w x h` image: `room` colour above row `horizon`, `table` below, and filled rectangles.
    fn scene_image(w: u32, h: u32, horizon: u32, rects: &[([u32; 4], [u8; 3])]) -> RgbImage {
        let mut data = Vec::with_capacity((w * h * 3) as usize);
        for v in 0..h {
            for u in 0..w {
                let mut c = if v < horizon { [90, 90, 100] } else { [150, 100, 60] };
                for (r, col) in rects {
                    if u >= r[0] && u < r[2] && v >= r[1] && v < r[3] {
                        c = *col;
                    }
                }
                data.extend_from_slice(&c);
            }
        }
        RgbImage::new(w, h, data).expect("test value")
    }

    #[test]
    fn blobs_are_the_objects_on_the_table_not_the_room_or_specks() {
        // Learn table (brown) against objects (red, blue) from a "robot" image.
        let robot = scene_image(100, 100, 0, &[([10, 10, 30, 30], [200, 30, 30]), ([50, 50, 70, 70], [30, 30, 200])]);
        let model = TableColourModel::learn(&robot, |i| {
            let p = robot.pixel((i % 100) as u32, (i / 100) as u32);
            Some(p == [150, 100, 60])
        })
        .expect("test value");
        // The glasses frame: room above row 100 (an unseen colour: foreground), a red object on
        // the table, a blue one standing at the far edge (it reaches into the room), a speck.
        let frame = scene_image(
            400,
            300,
            100,
            &[
                ([60, 150, 120, 230], [200, 30, 30]),
                ([250, 60, 320, 160], [30, 30, 200]),
                ([200, 250, 204, 254], [200, 30, 30]),
            ],
        );
        let blobs = find_blobs(
            &frame,
            Some(&model),
            &BlobOptions { min_area_px: 400, rare_fraction: 0.0, ..BlobOptions::default() },
        );
        assert_eq!(blobs.len(), 2, "{blobs:?}");
        let red = blobs.iter().find(|b| b.centroid_px[0] < 200.0).expect("test value");
        assert!((red.centroid_px[0] - 89.5).abs() < 3.0 && (red.centroid_px[1] - 189.5).abs() < 3.0, "{red:?}");
        // The blue one keeps the part inside the table (rows 100..160).
        let blue = blobs.iter().find(|b| b.centroid_px[0] > 200.0).expect("test value");
        assert!(blue.box_px[1] >= 98 && blue.box_px[3] <= 162, "{blue:?}");
    }

    #[test]
    fn rare_colours_are_objects_without_any_colour_model() {
        // A frame of table and room (common colours) with three small objects of their own
        // colours and a white one the colour of a cloth's squares (common, so not found).
        let mut rects = vec![
            ([100, 200, 130, 240], [200, 30, 30]),
            ([300, 180, 330, 240], [30, 160, 40]),
            ([500, 220, 560, 250], [230, 200, 40]),
            ([700, 200, 740, 260], [240, 240, 240]),
        ];
        for k in 0..12 {
            let u = 40 + 70 * k;
            rects.push(([u, 320, u + 50, 370], [240, 240, 240]));
        }
        let frame = scene_image(900, 500, 120, &rects);
        let blobs = find_blobs(&frame, None, &BlobOptions { min_area_px: 400, ..BlobOptions::default() });
        let mut xs: Vec<f64> = blobs.iter().map(|b| b.centroid_px[0]).collect();
        xs.sort_by(f64::total_cmp);
        assert_eq!(xs.len(), 3, "{blobs:?}");
        for (x, want) in xs.iter().zip([114.5, 314.5, 529.5]) {
            assert!((x - want).abs() < 3.0, "{x} vs {want}");
        }
        // The colour-model path needs its model.
        let none = BlobOptions { rare_fraction: 0.0, ..BlobOptions::default() };
        assert!(find_blobs(&frame, None, &none).is_empty());
    }

    #[test]
    fn gaze_geometry_gives_a_hidden_part_to_the_object_in_front() {
        let cam = camera();
        let pose = truth();
        let eye = pose.translation;
        // A small jar in front of a tall box on the same line of sight: the gaze on the jar is on
        // the box's silhouette too, but not on any part of the box the glasses see.
        let back = DVec3::new(0.7, 0.0, 0.85);
        let front = eye + (back - eye) * 0.8;
        let jar = Superquadric::upright([0.04, 0.04, 0.05], [0.3, 1.0], front, 0.0);
        let box_ = Superquadric::upright([0.05, 0.05, 0.10], [0.1, 0.1], back, 0.0);
        let inv = pose.inverse();
        let on = cam.project(inv.transform_point3(jar.center_m)).expect("test value");
        let g = gaze_geometry(&cam, &pose, on, &[jar, box_]);
        assert_eq!(g.len(), 2, "{g:?}");
        assert!(g[0].distance_px < 1.0, "{:?}", g[0]);
        assert!(g[1].distance_px > 5.0, "{:?}", g[1]);
    }
}
