//! Progress reports and cancellation for the long calls: encoding a mesh or a volume,
//! decoding, extracting a surface.
//!
//! A caller wraps its callback in a [`Reporter`] and passes [`Reporter::progress`] down; each
//! stage reports the fraction of the whole call done so far through a [`Progress`], which maps
//! the stage's own `[0, 1]` onto its share of the call. The reporter serialises the calls (the
//! callback is never entered twice at once, whichever thread reports), keeps the fraction
//! non-decreasing, and once the callback has asked to stop every later report fails with
//! [`Error::Cancelled`], so the call returns at its next report.

use crate::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};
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
}

/// A callback `(stage, fraction of the whole call) -> go on?`, called one at a time with
/// non-decreasing fractions; after it returns false it is not called again.
pub struct Reporter<F> {
    state: Mutex<(F, f64)>,
    stopped: AtomicBool,
}

impl<F: FnMut(Stage, f64) -> bool + Send> Reporter<F> {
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
        let (f, last) = &mut *guard;
        let fraction = fraction.clamp(*last, 1.0);
        *last = fraction;
        let go_on = f(stage, fraction);
        if !go_on {
            self.stopped.store(true, Ordering::Release);
        }
        go_on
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
    }
}
