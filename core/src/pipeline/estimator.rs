//! The robot side as a job that can run anywhere: a frame due for estimation
//! ([`EstimateJob`]: the frame and the options it is estimated with) becomes an [`Estimated`]
//! (the record, the colour image, and the crops cut and embedded ahead of delivery). A log run
//! does the job in line; `gazepick live` on a second thread, so that a trigger never waits
//! behind an estimate ([`super::LogRun::defer_estimates`]).

use super::*;
use crate::matching::embed::Embedding;
use crate::robot::fusion::Fusion;
use crate::robot::project::RobotCrop;
use crate::session::embed_robot_crops;

/// A robot estimate's crops cut and embedded ahead of its delivery ([`prepare_estimate`]).
#[derive(Debug, Clone)]
pub struct PreparedCrops {
    crops: Vec<RobotCrop>,
    embeddings: Vec<Embedding>,
}

/// Cut `rec`'s crops from `image` and embed them now, as [`deliver_estimate`] does on delivery
/// (fills `rec.crops` and `rec.embed_ms`). `None` when `rec` has no estimate or camera.
pub fn prepare_estimate(
    rec: &mut EstimateRecord,
    image: &RgbImage,
    embedder: &dyn Embedder,
    variant: CropVariant,
    clock: &dyn Fn() -> f64,
) -> Result<Option<PreparedCrops>> {
    let Some(camera) = &rec.camera else { return Ok(None) };
    if rec.estimate.is_none() {
        return Ok(None);
    }
    let t0 = clock();
    let crops = robot_crops(image, camera, &rec.masks)?;
    let embeddings = embed_robot_crops(embedder, variant, &crops)?;
    rec.crops = crops.len();
    rec.embed_ms = clock() - t0;
    Ok(Some(PreparedCrops { crops, embeddings }))
}

/// Deliver an estimate whose crops [`prepare_estimate`] embedded: the same answers as
/// [`deliver_estimate`] on the same record and image, without the network on this thread.
pub fn deliver_prepared(
    session: &mut Session<'_>,
    rec: &EstimateRecord,
    prepared: PreparedCrops,
) -> Result<Vec<Answer>> {
    let Some(est) = &rec.estimate else { return Ok(Vec::new()) };
    let PreparedCrops { crops, embeddings } = prepared;
    session.add_estimate_embedded(rec.stamp_ns, &est.objects, &crops, embeddings, rec.background.clone())
}

/// A robot frame due for estimation and what it is estimated with.
#[derive(Debug, Clone)]
pub struct EstimateJob {
    /// The frame.
    pub frame: RobotFrame,
    /// The run's options when it became due (their base frame is the one the log's TF has).
    pub opts: RunOptions,
    /// The log's name, for errors.
    pub input: String,
}

/// A frame estimated: the record, its colour image and crops, and a warning (no TF to the base
/// frame).
#[derive(Debug, Clone)]
pub struct Estimated {
    /// The record ([`estimate_frame`]'s, with its crops counted and timed).
    pub rec: EstimateRecord,
    /// The colour image it was made on.
    pub image: RgbImage,
    /// Its crops, embedded.
    pub prepared: Option<PreparedCrops>,
    /// What it worked around.
    pub warning: Option<String>,
}

impl EstimateJob {
    /// The frame's stamp, ns.
    pub fn stamp_ns(&self) -> i64 {
        self.frame.stamp_ns
    }

    /// Depth to superquadrics (folded into `fusion` when the run fuses views: [`fusion_for`]),
    /// masks, and the crops embedded with `embedder` (the session's).
    pub fn run(
        &self,
        embedder: &dyn Embedder,
        fusion: Option<&mut Fusion>,
        clock: &dyn Fn() -> f64,
    ) -> Result<Estimated> {
        let (mut rec, image, warning) = estimate_frame(&self.frame, &self.input, &self.opts, fusion, clock)?;
        let prepared = prepare_estimate(&mut rec, &image, embedder, self.opts.variant, clock)?;
        Ok(Estimated { rec, image, prepared, warning })
    }
}
