//! The cost of some work on a shared machine: the minimum over many short
//! batches. Criterion's mean includes the time the thread waited for a core,
//! while a batch that was never preempted shows the cost of the work itself.

use std::time::Instant;

/// Minimum over `batches` batches of `per_batch` calls of `f`, per call, in µs.
pub fn min_us(batches: usize, per_batch: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..batches {
        let t0 = Instant::now();
        for _ in 0..per_batch {
            f();
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e6 / per_batch as f64);
    }
    best
}
