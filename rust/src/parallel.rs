//! The thread pool the batch kernels share, and how work is split over it.
//!
//! The pool is spheremap's own (not rayon's global one), so that
//! `set_num_threads` can resize it without touching a host application's
//! rayon use. Its size is, in order: the last `set_num_threads(n)`, the
//! environment variable `SPHEREMAP_NUM_THREADS`, or the number of cores.
//!
//! Inputs shorter than [`PARALLEL_MIN_ITEMS`] run on the calling thread: for
//! them waking a worker costs more than the work.

use rayon::prelude::*;
use std::sync::{Arc, RwLock};

/// Below this many items a kernel runs on the calling thread.
///
/// A sphere-map vertex costs about a nanosecond on one AVX-512 core and a
/// rayon fork-join round trip some microseconds, so splitting pays only from
/// a few tens of thousands of vertices on.
pub const PARALLEL_MIN_ITEMS: usize = 1 << 16;

/// The fewest items per task once a kernel runs in parallel: large enough
/// that the per-task overhead vanishes. A multiple of every backend's lane
/// count.
pub const CHUNK_ITEMS: usize = 1 << 14;

struct Pool {
    threads: usize,
    pool: Option<Arc<rayon::ThreadPool>>,
}

static POOL: RwLock<Pool> = RwLock::new(Pool { threads: 0, pool: None });

fn default_threads() -> usize {
    std::env::var("SPHEREMAP_NUM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Sets the number of threads the kernels use; 0 restores the default.
///
/// Returns an error message when the pool cannot be built.
pub fn set_num_threads(n: usize) -> Result<(), String> {
    let threads = if n == 0 { default_threads() } else { n };
    let mut guard = POOL.write().unwrap_or_else(|e| e.into_inner());
    if guard.threads == threads && (threads == 1 || guard.pool.is_some()) {
        return Ok(());
    }
    guard.pool = None;
    if threads > 1 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("spheremap-{i}"))
            .build()
            .map_err(|e| format!("could not start {threads} threads: {e}"))?;
        guard.pool = Some(Arc::new(pool));
    }
    guard.threads = threads;
    Ok(())
}

/// The number of threads the kernels use.
pub fn num_threads() -> usize {
    {
        let guard = POOL.read().unwrap_or_else(|e| e.into_inner());
        if guard.threads != 0 {
            return guard.threads;
        }
    }
    // First use: build the default pool. If that fails, run single-threaded.
    if set_num_threads(0).is_err() {
        let mut guard = POOL.write().unwrap_or_else(|e| e.into_inner());
        guard.threads = 1;
    }
    POOL.read().unwrap_or_else(|e| e.into_inner()).threads
}

fn pool_for(items: usize) -> Option<Arc<rayon::ThreadPool>> {
    if items < PARALLEL_MIN_ITEMS || num_threads() <= 1 {
        return None;
    }
    POOL.read().unwrap_or_else(|e| e.into_inner()).pool.clone()
}

/// Runs `f` over matching chunks of two inputs and one output.
///
/// `a`, `b` and `out` hold `items` items of `a_len`, `b_len` and `out_len`
/// elements each (so `a.len() == items * a_len`, and so on; the caller has
/// checked that). `f` sees whole items only.
pub fn zip3<T: Send + Sync, U: Send + Sync>(
    a: &[T],
    a_len: usize,
    b: &[T],
    b_len: usize,
    out: &mut [U],
    out_len: usize,
    f: impl Fn(&[T], &[T], &mut [U]) + Sync + Send,
) {
    let items = out.len() / out_len.max(1);
    match pool_for(items) {
        None => f(a, b, out),
        Some(pool) => pool.install(|| {
            // About eight tasks per thread balance the load; longer tasks than
            // CHUNK_ITEMS keep the kernels' prefetching ahead of the loads
            // for longer (each task starts cold). With non-temporal stores
            // this took 1e7 vertices on 2 threads from 85% to 91% of the
            // streaming loop's speed.
            let chunk = items.div_ceil(8 * pool.current_num_threads()).max(CHUNK_ITEMS).next_multiple_of(64);
            a.par_chunks(chunk * a_len)
                .zip(b.par_chunks(chunk * b_len))
                .zip(out.par_chunks_mut(chunk * out_len))
                .for_each(|((a, b), out)| f(a, b, out));
        }),
    }
}

/// Runs `f` over matching chunks of one input and one output.
pub fn zip2<T: Send + Sync, U: Send + Sync>(
    a: &[T],
    a_len: usize,
    out: &mut [U],
    out_len: usize,
    f: impl Fn(&[T], &mut [U]) + Sync + Send,
) {
    zip3(a, a_len, a, a_len, out, out_len, |a, _, out| f(a, out));
}

/// The pool, whenever more than one thread is configured, regardless of how
/// much work there is: for callers that size their own tasks (the
/// rasterizer's tiles) rather than splitting a flat array.
fn pool_always() -> Option<Arc<rayon::ThreadPool>> {
    if num_threads() <= 1 {
        return None;
    }
    POOL.read().unwrap_or_else(|e| e.into_inner()).pool.clone()
}

/// `f(0), f(1), ..., f(tasks - 1)` on the pool, balanced dynamically (a
/// thread that finishes early takes the next task), results in task order.
///
/// On one thread the tasks run in order on the calling thread.
pub fn map_tasks<T: Send>(tasks: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    match pool_always() {
        None => (0..tasks).map(f).collect(),
        Some(pool) => pool.install(|| (0..tasks).into_par_iter().map(&f).collect()),
    }
}

/// Runs `f(first, chunk)` over consecutive chunks of `chunk` items of
/// `data` on the pool; `first` is the index of the chunk's first item.
/// Runs on the calling thread when there are fewer than
/// [`PARALLEL_MIN_ITEMS`] items.
pub fn for_each_chunk_mut<T: Send>(data: &mut [T], chunk: usize, f: impl Fn(usize, &mut [T]) + Sync + Send) {
    let chunk = chunk.max(1);
    match pool_for(data.len()) {
        None => f(0, data),
        Some(pool) => pool.install(|| {
            data.par_chunks_mut(chunk)
                .enumerate()
                .for_each(|(i, c)| f(i * chunk, c));
        }),
    }
}
