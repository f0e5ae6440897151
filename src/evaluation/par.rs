//! Iteration over independent jobs: on rayon's pool with the `parallel`
//! feature, one after another on the calling thread without it. Both return
//! an iterator with the same `map(..).collect()` interface, so the callers
//! are written once.

/// The jobs of `items`, in parallel when the `parallel` feature is on.
#[cfg(feature = "parallel")]
pub(crate) fn jobs<T: Sync>(items: &[T]) -> rayon::slice::Iter<'_, T> {
    use rayon::prelude::*;
    items.par_iter()
}

/// The jobs of `items`, in order on the calling thread (no `parallel` feature).
#[cfg(not(feature = "parallel"))]
pub(crate) fn jobs<T: Sync>(items: &[T]) -> std::slice::Iter<'_, T> {
    items.iter()
}

/// Run `f` on a pool of `threads` worker threads (0: one per core) and return
/// its result and the number of threads used.
#[cfg(feature = "parallel")]
pub(crate) fn with_threads<R: Send>(
    threads: usize,
    f: impl FnOnce() -> R + Send,
) -> Result<(R, usize), super::EvaluationError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| super::EvaluationError::ThreadPool {
            threads,
            reason: e.to_string(),
        })?;
    Ok((pool.install(f), pool.current_num_threads()))
}

/// Run `f` on the calling thread (no `parallel` feature): one thread used,
/// whatever `threads` asks for.
#[cfg(not(feature = "parallel"))]
pub(crate) fn with_threads<R: Send>(
    _threads: usize,
    f: impl FnOnce() -> R + Send,
) -> Result<(R, usize), super::EvaluationError> {
    Ok((f(), 1))
}
