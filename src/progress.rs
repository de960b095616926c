//! Progress reporting and cancellation for long stages.
//!
//! A [`Progress`] wraps an optional callback `(stage, fraction) -> keep_going`. Stages call
//! [`Progress::report`] from the calling thread only (never from rayon workers), so a host's
//! callback (MeshLab's, a GUI's) is always invoked on the thread that started the work.
//! Fractions reported within one stage are monotone and the stage ends with 1.0.
//!
//! A sink also carries the analysis's rayon pool: parallel work goes through
//! [`Progress::install`] (or [`par_map`], which runs chunks in the pool and reports between
//! them), so `Params::threads` is honoured while the callback stays on the caller's thread.
//! Results are the same for any thread count because each element is computed on its own.
//!
//! Work that cannot be cut into small elements (one deformable alignment runs for seconds)
//! goes through [`Progress::polled`]: it runs on a helper thread and advances a shared
//! [`Ticker`], which the calling thread reads and reports every [`REPORT_INTERVAL`]; a cancel
//! sets the ticker's flag, which the work polls (e.g. once per conjugate-gradient iteration).
//! Inside such work, [`Progress::polling`] turns the ticker into a sink, so that code taking
//! a [`Progress`] (a [`crate::spatial::PointIndex`] build, [`par_map`]) stops there too.

use std::cell::Cell;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::error::{Error, Result};

/// The pipeline's stages, in order. The numeric values are those of the C `gisd_stage`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// Sampling, normals, resampling and the topology graph.
    Samples = 0,
    /// MLS curvature per sample and per caller vertex.
    Curvature = 1,
    /// Feature lines / peaks and the annotated feature graph.
    Features = 2,
    /// Randomized graph matching (discrete symmetries).
    Matching = 3,
    /// Deformable alignment and region growing (dense symmetries).
    Symmetries = 4,
}

impl Stage {
    /// All stages in pipeline order.
    pub const ALL: [Stage; 5] = [
        Stage::Samples,
        Stage::Curvature,
        Stage::Features,
        Stage::Matching,
        Stage::Symmetries,
    ];

    /// Lower-case name, as used in JSON timings and messages.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Samples => "sampling",
            Stage::Curvature => "curvature",
            Stage::Features => "features",
            Stage::Matching => "matching",
            Stage::Symmetries => "deformation",
        }
    }
}

/// The callback type: receives the stage and a fraction in [0, 1]; returns `false` to cancel.
pub type ProgressFn<'a> = dyn FnMut(Stage, f64) -> bool + 'a;

/// Progress sink for one stage, mapping the stage's own [0, 1] onto a sub-range of the
/// callback's range (see [`Progress::sub`]).
pub struct Progress<'a, 'b> {
    callback: Option<&'a mut ProgressFn<'b>>,
    stage: Stage,
    lo: f64,
    hi: f64,
    /// Last value reported, shared with sub-sinks so the stage's values stay monotone.
    last: Rc<Cell<f64>>,
    /// Pool for parallel work; `None` = rayon's global pool.
    pool: Option<Arc<rayon::ThreadPool>>,
    /// Cancels the sink once cancelled (see [`Progress::polling`]).
    ticker: Option<&'a Ticker>,
}

impl<'a, 'b> Progress<'a, 'b> {
    /// A sink that reports nothing and never cancels.
    pub fn none() -> Progress<'static, 'static> {
        Progress {
            callback: None,
            stage: Stage::Samples,
            lo: 0.0,
            hi: 1.0,
            last: Rc::new(Cell::new(0.0)),
            pool: None,
            ticker: None,
        }
    }

    /// A sink for work running inside [`Progress::polled`]: it reports nothing and cancels
    /// once `ticker` is cancelled; parallel work runs in the current pool (the polled
    /// work's).
    pub fn polling(ticker: &'a Ticker) -> Progress<'a, 'static> {
        Progress {
            ticker: Some(ticker),
            ..Progress::none()
        }
    }

    /// A sink reporting `stage` through `callback` over the full range [0, 1], running
    /// parallel work in `pool` (rayon's global pool when `None`).
    pub fn new(
        callback: Option<&'a mut ProgressFn<'b>>,
        stage: Stage,
        pool: Option<Arc<rayon::ThreadPool>>,
    ) -> Self {
        Progress {
            callback,
            stage,
            lo: 0.0,
            hi: 1.0,
            last: Rc::new(Cell::new(0.0)),
            pool,
            ticker: None,
        }
    }

    /// The stage this sink reports.
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// Reports `fraction` (of this sink's range) and returns `Err(Cancelled)` when the
    /// callback asks to stop. Values are clamped and never go backwards.
    pub fn report(&mut self, fraction: f64) -> Result<()> {
        let f = if fraction.is_finite() {
            fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let value = (self.lo + (self.hi - self.lo) * f).max(self.last.get());
        self.last.set(value);
        if let Some(cb) = self.callback.as_mut() {
            if !cb(self.stage, value) {
                return Err(Error::Cancelled);
            }
        }
        self.ticker.map_or(Ok(()), Ticker::check)
    }

    /// Runs `op` in this analysis's thread pool (any rayon call inside uses that pool).
    pub fn install<R: Send>(&self, op: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(pool) => pool.install(op),
            None => op(),
        }
    }

    /// A sink for a sub-step covering [a, b] of this sink's range; reborrows the callback.
    pub fn sub<'c>(&'c mut self, a: f64, b: f64) -> Progress<'c, 'b> {
        let span = self.hi - self.lo;
        Progress {
            callback: self.callback.as_deref_mut(),
            stage: self.stage,
            lo: self.lo + span * a.clamp(0.0, 1.0),
            hi: self.lo + span * b.clamp(0.0, 1.0),
            last: Rc::clone(&self.last),
            pool: self.pool.clone(),
            ticker: self.ticker,
        }
    }
}

impl Progress<'_, '_> {
    /// Runs `op` in this sink's pool on a helper thread while the calling thread reports
    /// the fraction `op` adds to its [`Ticker`] every [`REPORT_INTERVAL`]. When the callback
    /// cancels, the ticker's flag is set and, once `op` has returned (it should poll
    /// [`Ticker::check`] often), the result is `Err(Cancelled)`.
    pub fn polled<T: Send>(&mut self, op: impl FnOnce(&Ticker) -> T + Send) -> Result<T> {
        let ticker = Ticker::default();
        let pool = self.pool.clone();
        let mut cancelled = self.report(0.0).is_err();
        if cancelled {
            ticker.cancel();
        }
        let out = std::thread::scope(|scope| {
            let (done, wait) = mpsc::channel();
            let ticker = &ticker;
            let worker = scope.spawn(move || {
                let run = || op(ticker);
                let out = match pool {
                    Some(pool) => pool.install(run),
                    None => run(),
                };
                // The receiver lives until this thread is joined: a send cannot fail.
                let _ = done.send(out);
            });
            let out = loop {
                match wait.recv_timeout(REPORT_INTERVAL) {
                    Ok(out) => break Some(out),
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        if !cancelled && self.report(ticker.fraction()).is_err() {
                            cancelled = true;
                            ticker.cancel();
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => break None,
                }
            };
            // A worker that did not send panicked: its panic goes on in this thread.
            if let Err(panic) = worker.join() {
                std::panic::resume_unwind(panic);
            }
            out.expect("a worker that returned has sent its result")
        });
        if cancelled {
            return Err(Error::Cancelled);
        }
        self.report(1.0)?;
        Ok(out)
    }
}

/// Progress and cancellation shared between [`Progress::polled`]'s worker and the thread
/// reporting for it.
#[derive(Debug, Default)]
pub struct Ticker {
    /// Fraction done, as `f64` bits.
    done: AtomicU64,
    cancelled: AtomicBool,
}

impl Ticker {
    /// Adds `amount` (a fraction of the whole work) to the fraction done.
    pub fn advance(&self, amount: f64) {
        let _ = self
            .done
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |bits| {
                Some((f64::from_bits(bits) + amount).to_bits())
            });
    }

    /// The fraction done so far.
    pub fn fraction(&self) -> f64 {
        f64::from_bits(self.done.load(Ordering::Relaxed))
    }

    /// Asks the work to stop.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    /// True once the work was asked to stop.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once the work was asked to stop.
    pub fn check(&self) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Cancelled)
        } else {
            Ok(())
        }
    }
}

/// Time [`par_map`] and [`Progress::polled`] aim at between two progress reports.
pub const REPORT_INTERVAL: Duration = Duration::from_millis(20);
/// Smallest chunk of [`par_map`]: enough elements that scheduling does not dominate.
const MIN_CHUNK: usize = 256;

/// Computes `f(i)` for every `i` in `0..n` in parallel, in chunks, reporting progress (and
/// checking for cancellation) between chunks on the calling thread. The output is in index
/// order and independent of the number of threads.
pub fn par_map<T, F>(n: usize, progress: &mut Progress, f: F) -> Result<Vec<T>>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    // Chunks adapt to the work per element so that reports (and cancellation checks) come
    // about every `REPORT_INTERVAL` whatever `n` and the cost of `f`; the output does not
    // depend on the chunking.
    let mut chunk = MIN_CHUNK;
    let mut out = Vec::with_capacity(n);
    let mut start = 0;
    progress.report(0.0)?;
    while start < n {
        let end = (start + chunk).min(n);
        let began = Instant::now();
        progress.install(|| out.par_extend((start..end).into_par_iter().map(&f)));
        let took = began.elapsed();
        if took < REPORT_INTERVAL / 2 {
            chunk *= 2;
        } else if took > REPORT_INTERVAL {
            chunk = (chunk / 2).max(MIN_CHUNK);
        }
        start = end;
        progress.report(start as f64 / n as f64)?;
    }
    progress.report(1.0)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sub_ranges_are_monotone_and_cancel() {
        let mut seen = Vec::new();
        let mut cb = |_s: Stage, f: f64| {
            seen.push(f);
            f < 0.9
        };
        let mut p = Progress::new(Some(&mut cb), Stage::Curvature, None);
        p.sub(0.0, 0.5).report(1.0).unwrap();
        p.report(0.2).unwrap(); // would go backwards: clamped to 0.5
        assert_eq!(p.sub(0.5, 1.0).report(1.0), Err(Error::Cancelled));
        assert_eq!(seen, vec![0.5, 0.5, 1.0]);
    }

    #[test]
    fn polled_reports_from_the_calling_thread_and_cancels() {
        let caller = std::thread::current().id();
        let mut reports = 0;
        let mut cb = |_s: Stage, f: f64| {
            assert_eq!(std::thread::current().id(), caller);
            reports += 1;
            f < 0.5
        };
        let mut p = Progress::new(Some(&mut cb), Stage::Symmetries, None);
        let out = p.polled(|t| {
            // Advances until asked to stop; the callback stops it at half way.
            while !t.is_cancelled() {
                t.advance(0.01);
                std::thread::sleep(Duration::from_millis(2));
            }
            t.fraction()
        });
        assert_eq!(out, Err(Error::Cancelled));
        assert!(reports >= 2, "{reports} reports");
        let mut p = Progress::none();
        assert_eq!(p.polled(|t| t.check().map(|_| 7)), Ok(Ok(7)));
        // A panic in the work reaches the caller as that panic.
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Progress::none().polled(|_| -> () { panic!("in the worker") })
        }));
        let message = caught.unwrap_err();
        assert_eq!(message.downcast_ref::<&str>(), Some(&"in the worker"));
    }

    #[test]
    fn polling_sinks_cancel_with_their_ticker() {
        let ticker = Ticker::default();
        let mut p = Progress::polling(&ticker);
        assert_eq!(p.sub(0.0, 0.5).report(0.3), Ok(()));
        ticker.cancel();
        assert_eq!(p.sub(0.5, 1.0).report(0.3), Err(Error::Cancelled));
        assert_eq!(par_map(10, &mut p, |i| i).err(), Some(Error::Cancelled));
    }

    #[test]
    fn par_map_keeps_order() {
        let mut p = Progress::none();
        let v = par_map(10_000, &mut p, |i| i * 2).unwrap();
        assert!(v.iter().enumerate().all(|(i, &x)| x == 2 * i));
    }
}
