//! Progress of a long evaluation ([`super::sweep`], [`super::compare`]), for a
//! caller that wants to show it (the command-line program draws a bar on a
//! terminal). The evaluation announces how many jobs it will run, then reports
//! each finished job; jobs may finish on several threads at once, so the
//! counters are atomic and the report callback must be `Send + Sync`.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A progress observer: silent by default, or a callback called with
/// (jobs done, jobs announced) after each announcement and each finished job.
///
/// Clones share the counters, so one observer can follow several evaluations
/// in turn (the totals add up).
#[derive(Clone, Default)]
pub struct Progress {
    inner: Option<Arc<Inner>>,
}

struct Inner {
    done: AtomicUsize,
    total: AtomicUsize,
    report: Box<dyn Fn(usize, usize) + Send + Sync>,
}

impl Progress {
    /// No reports (the default).
    pub fn silent() -> Self {
        Self::default()
    }

    /// Call `report(done, total)` whenever a job is announced or finished.
    pub fn new(report: impl Fn(usize, usize) + Send + Sync + 'static) -> Self {
        Self {
            inner: Some(Arc::new(Inner {
                done: AtomicUsize::new(0),
                total: AtomicUsize::new(0),
                report: Box::new(report),
            })),
        }
    }

    /// Announce `jobs` more jobs.
    pub(crate) fn expect(&self, jobs: usize) {
        if let Some(i) = &self.inner {
            let total = i.total.fetch_add(jobs, Ordering::Relaxed) + jobs;
            (i.report)(i.done.load(Ordering::Relaxed), total);
        }
    }

    /// One announced job finished.
    pub(crate) fn finished_one(&self) {
        if let Some(i) = &self.inner {
            let done = i.done.fetch_add(1, Ordering::Relaxed) + 1;
            (i.report)(done, i.total.load(Ordering::Relaxed));
        }
    }

    /// (jobs done, jobs announced) so far; (0, 0) when silent.
    pub fn counts(&self) -> (usize, usize) {
        self.inner.as_ref().map_or((0, 0), |i| {
            (
                i.done.load(Ordering::Relaxed),
                i.total.load(Ordering::Relaxed),
            )
        })
    }
}

impl fmt::Debug for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.inner {
            None => f.write_str("Progress::silent"),
            Some(_) => {
                let (done, total) = self.counts();
                write!(f, "Progress({done}/{total})")
            }
        }
    }
}

/// Observers carry no setting that changes a result: any two compare equal, so
/// options that differ only in how they report progress are the same options.
impl PartialEq for Progress {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn reports_counts_and_shares_them_between_clones() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s = seen.clone();
        let p = Progress::new(move |d, t| s.lock().unwrap().push((d, t)));
        let q = p.clone();
        p.expect(2);
        q.finished_one();
        p.finished_one();
        assert_eq!(*seen.lock().unwrap(), [(0, 2), (1, 2), (2, 2)]);
        assert_eq!(q.counts(), (2, 2));
        let silent = Progress::silent();
        silent.expect(3);
        silent.finished_one();
        assert_eq!(silent.counts(), (0, 0));
        assert_eq!(format!("{silent:?}"), "Progress::silent");
    }
}
