//! `gazepick live`'s estimator thread: robot frames are estimated (depth to superquadrics, masks,
//! crops embedded) beside the worker that answers triggers, at a lower scheduling priority
//! (nice 10 on Linux), so that on one core a trigger's answer does not wait behind an estimate.
//! The worker hands it one job at a time ([`gazepick_core::pipeline::LogRun::next_job`]: latest
//! wins, the backlog is the one frame being estimated) and gets the result back through its
//! inbox.

use std::sync::{Arc, Condvar, Mutex, PoisonError};

use gazepick_core::matching::embed::Embedder;
use gazepick_core::pipeline::{EstimateJob, Estimated};
use gazepick_core::robot::fusion::Fusion;

/// The job handed to the thread, and whether to stop.
#[derive(Debug, Default)]
struct Slot {
    job: Option<EstimateJob>,
    stop: bool,
}

/// The worker's side of the thread.
#[derive(Debug, Clone, Default)]
pub struct Estimator {
    slot: Arc<(Mutex<Slot>, Condvar)>,
}

impl Estimator {
    /// Hand `job` to the thread (the worker hands one only when the last one came back).
    pub fn submit(&self, job: EstimateJob) {
        let (lock, ready) = &*self.slot;
        lock.lock().unwrap_or_else(PoisonError::into_inner).job = Some(job);
        ready.notify_one();
    }

    /// Ask the thread to stop once its job is done.
    pub fn stop(&self) {
        let (lock, ready) = &*self.slot;
        lock.lock().unwrap_or_else(PoisonError::into_inner).stop = true;
        ready.notify_one();
    }

    /// The thread's loop: each job estimated with `embedder` and `clock`, folded into `fusion`
    /// (the run's views, [`gazepick_core::pipeline::LogRun::take_fusion`]) and given to `done`,
    /// until [`Estimator::stop`]; returns the fusion, for the frame still due at the end.
    pub fn serve(
        &self,
        embedder: &dyn Embedder,
        mut fusion: Option<Fusion>,
        clock: &dyn Fn() -> f64,
        done: &dyn Fn(gazepick_core::Result<Estimated>),
    ) -> Option<Fusion> {
        lower_priority();
        let (lock, ready) = &*self.slot;
        loop {
            let job = {
                let mut s = lock.lock().unwrap_or_else(PoisonError::into_inner);
                while s.job.is_none() && !s.stop {
                    s = ready.wait(s).unwrap_or_else(PoisonError::into_inner);
                }
                match s.job.take() {
                    Some(job) => job,
                    None => return fusion,
                }
            };
            done(job.run(embedder, fusion.as_mut(), clock));
        }
    }
}

/// This thread at nice 10 (Linux): when both are runnable on one core the worker gets about 90 %
/// of it (CFS weights 1024 : 110), and the estimator is not starved by other processes as it
/// would be at `SCHED_IDLE` (weight 3; docs/DECISIONS.md). Said once if the system refuses.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        use thread_priority::unix::{
            set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy, ThreadSchedulePolicy,
        };
        use thread_priority::{ThreadPriority, ThreadPriorityValue};
        // The crate maps 0..=99 onto nice 19..=-20: 22 is nice 10.
        let nice_10 = ThreadPriorityValue::try_from(22u8).map(ThreadPriority::Crossplatform);
        let other = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other);
        let set = nice_10
            .map_err(|e| e.to_string())
            .and_then(|p| set_thread_priority_and_policy(thread_native_id(), p, other).map_err(|e| format!("{e:?}")));
        if let Err(e) = set {
            eprintln!(
                "warning: the estimator thread keeps its priority ({e}): on one core triggers share it with estimates"
            );
        }
    }
}
