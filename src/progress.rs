//! Progress reports and cancellation for the long calls: encoding a mesh or a volume,
//! decoding, extracting a surface.
//!
//! A caller wraps its callback in a [`Reporter`] and passes [`Reporter::progress`] down; each
//! stage reports the fraction of the whole call done so far through a [`Progress`], which maps
//! the stage's own `[0, 1]` onto its share of the call. The reporter serialises the calls (the
//! callback is never entered twice at once, whichever thread reports), keeps the fraction
//! non-decreasing, and once the callback has asked to stop every later report fails with
//! [`Error::Cancelled`], so the call returns at its next report.
//!
//! Stages report as they go, per slab, plane, sweep or bit plane and never per sample, so
//! that reports stay cheap; inside a parallel loop a [`Counter`] adds up the work done on
//! every thread and reports it as a fraction of the whole.

use crate::{Error, Result};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

/// What a long call is doing when it reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// The signed-distance transform of a mesh (paper IV).
    Distance,
    /// Quantisation, the wavelet transform and thresholding (paper V).
    Transform,
    /// Zerotree coding, and fitting the file to a size or quality target (paper VI).
    Coding,
    /// Decoding coefficients and the inverse transform.
    Decoding,
    /// Marching cubes on a decoded volume.
    Surface,
}

/// Something that receives reports; [`Reporter`] is the one implementation.
trait Sink: Sync {
    /// Passes `fraction` of the whole call on; false once the call should stop.
    fn report(&self, stage: Stage, fraction: f64) -> bool;
    /// True once the call should stop.
    fn stopped(&self) -> bool;
}

/// A callback `(stage, fraction of the whole call) -> go on?`, called one at a time with
/// non-decreasing fractions; after it returns false it is not called again.
pub struct Reporter<F> {
    state: Mutex<(F, f64)>,
    stopped: AtomicBool,
}

impl<F: FnMut(Stage, f64) -> bool + Send> Reporter<F> {
    /// A reporter calling `f(stage, fraction)`; `f` returns false to cancel.
    pub fn new(f: F) -> Self {
        Reporter {
            state: Mutex::new((f, 0.0)),
            stopped: AtomicBool::new(false),
        }
    }

    /// The progress of a whole call, to pass to the functions that take one.
    pub fn progress(&self) -> Progress<'_> {
        Progress {
            sink: Some(self),
            lo: 0.0,
            span: 1.0,
        }
    }

    /// True once the callback asked to stop.
    pub fn cancelled(&self) -> bool {
        self.stopped.load(Ordering::Acquire)
    }
}

impl<F: FnMut(Stage, f64) -> bool + Send> Sink for Reporter<F> {
    fn report(&self, stage: Stage, fraction: f64) -> bool {
        if self.cancelled() {
            return false;
        }
        let mut guard = match self.state.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        };
        // Another thread's report may have stopped the call while this one waited.
        if self.cancelled() {
            return false;
        }
        let (f, last) = &mut *guard;
        let fraction = fraction.clamp(*last, 1.0);
        *last = fraction;
        let go_on = f(stage, fraction);
        if !go_on {
            self.stopped.store(true, Ordering::Release);
        }
        go_on
    }

    fn stopped(&self) -> bool {
        self.cancelled()
    }
}

/// Where a stage reports: a share `[lo, lo + span]` of a whole call's progress, or nowhere.
#[derive(Clone, Copy)]
pub struct Progress<'a> {
    sink: Option<&'a dyn Sink>,
    lo: f64,
    span: f64,
}

impl Progress<'static> {
    /// Reports go nowhere and nothing is cancelled.
    pub const NONE: Progress<'static> = Progress {
        sink: None,
        lo: 0.0,
        span: 1.0,
    };
}

impl<'a> Progress<'a> {
    /// The part `[from, to]` (fractions of this one) as a progress of its own.
    pub fn part(&self, from: f64, to: f64) -> Progress<'a> {
        Progress {
            sink: self.sink,
            lo: self.lo + self.span * from,
            span: self.span * (to - from),
        }
    }

    /// Reports that `fraction` of this part is done; fails with [`Error::Cancelled`] when the
    /// callback asked (now or before) to stop.
    pub fn report(&self, stage: Stage, fraction: f64) -> Result<()> {
        let Some(sink) = self.sink else {
            return Ok(());
        };
        let f = if fraction.is_finite() {
            fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if sink.report(stage, self.lo + self.span * f) {
            Ok(())
        } else {
            Err(Error::Cancelled)
        }
    }

    /// Fails with [`Error::Cancelled`] when the callback has asked to stop, without calling
    /// it: for loops that report less often than they should notice a cancel.
    pub fn check(&self) -> Result<()> {
        match self.sink {
            Some(sink) if sink.stopped() => Err(Error::Cancelled),
            _ => Ok(()),
        }
    }

    /// A counter of `total` units of work of `stage`, which threads add to as they finish
    /// pieces of it; each addition reports the fraction of the total done.
    pub fn counter(&self, stage: Stage, total: u64) -> Counter<'a> {
        Counter {
            progress: *self,
            stage,
            total: total.max(1) as f64,
            done: AtomicU64::new(0),
        }
    }
}

/// Work done so far on a stage, shared by the threads doing it ([`Progress::counter`]).
pub struct Counter<'a> {
    progress: Progress<'a>,
    stage: Stage,
    total: f64,
    done: AtomicU64,
}

impl Counter<'_> {
    /// Counts `n` more units done and reports the fraction of the total done; fails with
    /// [`Error::Cancelled`] when the callback asked to stop.
    pub fn add(&self, n: u64) -> Result<()> {
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        self.progress.report(self.stage, done as f64 / self.total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_map_onto_the_whole_call_and_never_go_back() {
        let seen = Mutex::new(Vec::new());
        let r = Reporter::new(|s, f| {
            seen.lock().unwrap().push((s, f));
            true
        });
        let p = r.progress();
        let second = p.part(0.5, 1.0);
        p.part(0.0, 0.5).report(Stage::Distance, 0.5).unwrap();
        second.report(Stage::Coding, 0.5).unwrap();
        second.report(Stage::Coding, 0.0).unwrap(); // not below the last
        Progress::NONE.report(Stage::Coding, 2.0).unwrap();
        let seen = seen.into_inner().unwrap();
        assert_eq!(
            seen,
            [
                (Stage::Distance, 0.25),
                (Stage::Coding, 0.75),
                (Stage::Coding, 0.75)
            ]
        );
    }

    #[test]
    fn a_false_stops_every_later_report() {
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let r = Reporter::new(|_, f| {
            calls.fetch_add(1, Ordering::Relaxed);
            f < 0.5
        });
        let p = r.progress();
        assert!(p.report(Stage::Decoding, 0.25).is_ok());
        assert!(matches!(
            p.report(Stage::Decoding, 0.75),
            Err(Error::Cancelled)
        ));
        assert!(r.cancelled());
        assert!(matches!(
            p.report(Stage::Surface, 1.0),
            Err(Error::Cancelled)
        ));
        assert_eq!(calls.load(Ordering::Relaxed), 2);
        assert!(matches!(p.check(), Err(Error::Cancelled)));
        assert!(Progress::NONE.check().is_ok());
    }

    #[test]
    fn a_counter_reports_the_work_of_every_thread_and_stops_them_all() {
        use rayon::prelude::*;
        let (calls, after) = (AtomicU64::new(0), AtomicU64::new(0));
        let said_stop = AtomicBool::new(false);
        let r = Reporter::new(|_, f| {
            calls.fetch_add(1, Ordering::Relaxed);
            if said_stop.load(Ordering::Relaxed) {
                after.fetch_add(1, Ordering::Relaxed);
            }
            let go_on = f < 0.25;
            if !go_on {
                said_stop.store(true, Ordering::Relaxed);
            }
            go_on
        });
        let c = r.progress().part(0.0, 0.5).counter(Stage::Distance, 100);
        // Every piece of 1 reports; one that reaches half of the part stops the call, and no
        // later report reaches the callback, from any thread.
        let out: Result<Vec<()>> = (0..200).into_par_iter().map(|_| c.add(1)).collect();
        assert!(matches!(out, Err(Error::Cancelled)));
        assert!(said_stop.load(Ordering::Relaxed));
        assert_eq!(after.load(Ordering::Relaxed), 0);
        assert!((1..=100).contains(&calls.load(Ordering::Relaxed)));
    }
}
