//! The thread pool the batch kernels share, and how work is split over it.
//!
//! The pool is spheremap's own (not rayon's global one), so that
//! `set_num_threads` can resize it without touching a host application's
//! rayon use. Its size is, in order: the last `set_num_threads(n)`, the
//! environment variable `SPHEREMAP_NUM_THREADS`, or the number of cores.
//!
//! Inputs shorter than [`PARALLEL_MIN_ITEMS`] run on the calling thread: for
//! them waking a worker costs more than the work, except for kernels that
//! ask for [`zip3_split_small`] with a part size that repays the wake-up.

use rayon::prelude::*;
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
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
    /// The process that started the pool's threads. After `fork` the child
    /// has none of them (only the forking thread survives), so a child that
    /// finds another process id here starts a pool of its own instead of
    /// waiting forever on workers that do not exist; OpenBLAS and PyTorch
    /// reset their pools in a forked child for the same reason.
    pid: u32,
}

static POOL: RwLock<Pool> = RwLock::new(Pool { threads: 0, pool: None, pid: 0 });

/// The most threads the pool takes: [`THREADS_PER_CORE`] per core.
///
/// More threads than that only add start-up time and contention (rayon
/// starts every thread of a pool when the pool is built: 4096 of them took
/// 10 s), so larger requests are refused and a larger
/// `SPHEREMAP_NUM_THREADS` is capped.
pub fn max_threads() -> usize {
    THREADS_PER_CORE * cores()
}

/// See [`max_threads`].
pub const THREADS_PER_CORE: usize = 8;

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn default_threads() -> usize {
    std::env::var("SPHEREMAP_NUM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .map_or_else(cores, |n| n.min(max_threads()))
}

/// Sets the number of threads the kernels use; 0 restores the default.
///
/// # Errors
/// A message when `n` exceeds [`max_threads`] or the threads cannot be
/// started; the pool and its thread count are then left as they were.
pub fn set_num_threads(n: usize) -> Result<(), String> {
    if n > max_threads() {
        return Err(format!(
            "n must be at most {} threads ({THREADS_PER_CORE} per core on this machine), got {n}",
            max_threads()
        ));
    }
    let threads = if n == 0 { default_threads() } else { n };
    let mut guard = POOL.write().unwrap_or_else(|e| e.into_inner());
    let pid = std::process::id();
    forget_if_forked(&mut guard, pid);
    if guard.threads == threads && guard.pool.is_some() {
        return Ok(());
    }
    // Build the new pool before dropping the old one, so that a failure
    // leaves the old pool, and the count reported for it, in place. A
    // count of one still gets its one worker: see [`worker_pool`].
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("spheremap-{i}"))
        .build()
        .map_err(|e| format!("could not start {threads} threads: {e}"))?;
    guard.pool = Some(Arc::new(pool));
    guard.threads = threads;
    guard.pid = pid;
    Ok(())
}

/// In a forked child, forgets the parent's pool (see [`Pool::pid`]).
///
/// The pool is leaked, not dropped: its worker threads do not exist in
/// this process, and nothing may wait for them.
fn forget_if_forked(guard: &mut Pool, pid: u32) {
    if guard.threads != 0 && guard.pid != pid {
        if let Some(old) = guard.pool.take() {
            core::mem::forget(old);
        }
        guard.threads = 0;
    }
}

/// The number of threads the kernels use.
pub fn num_threads() -> usize {
    {
        let guard = POOL.read().unwrap_or_else(|e| e.into_inner());
        if guard.threads != 0 && guard.pid == std::process::id() {
            return guard.threads;
        }
    }
    // First use: build the default pool. First use after a fork: build a
    // pool of the parent's size. If that fails, run single-threaded.
    let inherited = {
        let guard = POOL.read().unwrap_or_else(|e| e.into_inner());
        if guard.pid != std::process::id() {
            guard.threads
        } else {
            0
        }
    };
    if set_num_threads(inherited).is_err() {
        let mut guard = POOL.write().unwrap_or_else(|e| e.into_inner());
        guard.pool = None;
        guard.threads = 1;
        guard.pid = std::process::id();
    }
    POOL.read().unwrap_or_else(|e| e.into_inner()).threads
}

fn pool_for(items: usize) -> Option<Arc<rayon::ThreadPool>> {
    if items < PARALLEL_MIN_ITEMS {
        return None;
    }
    pool_always()
}

/// Set when the call the current thread runs should stop early (Ctrl-C).
///
/// A binding that runs long work installs a flag with [`with_cancel`] and
/// raises it from the thread that polls for signals; the functions below
/// look at it between tasks and between blocks of [`CANCEL_BLOCK_ITEMS`],
/// skip the rest of the work once it is up, and leave the outputs partly
/// written. The caller then reports the interruption ([`Cancelled`]).
pub type CancelFlag = Arc<AtomicBool>;

/// The work was stopped by a raised [`CancelFlag`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cancelled;

/// Items a serial kernel call runs between two looks at the cancel flag:
/// well under a millisecond of work for every kernel.
pub const CANCEL_BLOCK_ITEMS: usize = 1 << 16;

thread_local! {
    static CANCEL: RefCell<Option<CancelFlag>> = const { RefCell::new(None) };
    static PROGRESS: RefCell<Option<Arc<Progress>>> = const { RefCell::new(None) };
}

/// How far the long calls made under [`with_progress`] have come: the tasks
/// of every [`map_tasks_counted`] they started, and how many of those ended.
#[derive(Debug, Default)]
pub struct Progress {
    total: AtomicUsize,
    done: AtomicUsize,
}

impl Progress {
    /// The share of the counted tasks done so far (0 before any is counted).
    pub fn fraction(&self) -> f64 {
        let total = self.total.load(Ordering::Relaxed);
        if total == 0 {
            return 0.0;
        }
        (self.done.load(Ordering::Relaxed) as f64 / total as f64).min(1.0)
    }
}

/// Runs `f` on this thread with `progress` counting its [`map_tasks_counted`] tasks.
pub fn with_progress<T>(progress: Arc<Progress>, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Arc<Progress>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let old = self.0.take();
            PROGRESS.with(|c| *c.borrow_mut() = old);
        }
    }
    let _restore = Restore(PROGRESS.with(|c| c.borrow_mut().replace(progress)));
    f()
}

/// Runs `f` on this thread with `flag` as the cancel flag of everything it
/// splits over the pool.
pub fn with_cancel<T>(flag: CancelFlag, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<CancelFlag>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let old = self.0.take();
            CANCEL.with(|c| *c.borrow_mut() = old);
        }
    }
    let _restore = Restore(CANCEL.with(|c| c.borrow_mut().replace(flag)));
    f()
}

fn current_cancel() -> Option<CancelFlag> {
    CANCEL.with(|c| c.borrow().clone())
}

/// Whether the work this thread runs has been told to stop.
pub fn cancelled() -> bool {
    CANCEL.with(|c| c.borrow().as_ref().is_some_and(|f| f.load(Ordering::Relaxed)))
}

/// The cancel flag of the call the current thread runs, carried to the
/// pool's workers (where [`cancelled`] sees none): a task that runs long
/// looks at it between its own steps, not only between tasks.
#[derive(Clone, Debug, Default)]
pub struct CancelToken(Option<CancelFlag>);

impl CancelToken {
    /// This thread's cancel flag ([`with_cancel`]), or one never raised.
    pub fn current() -> CancelToken {
        CancelToken(current_cancel())
    }

    /// Whether the work has been told to stop.
    #[inline]
    pub fn raised(&self) -> bool {
        raised(&self.0)
    }
}

fn raised(flag: &Option<CancelFlag>) -> bool {
    flag.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// Runs `f` over matching chunks of two inputs and one output.
///
/// `a`, `b` and `out` hold `items` items of `a_len`, `b_len` and `out_len`
/// elements each (so `a.len() == items * a_len`, and so on; the caller has
/// checked that). `f` sees whole items only. Under a cancel flag
/// ([`with_cancel`]) a raised flag skips the chunks not yet started.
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
    let cancel = current_cancel();
    match pool_for(items) {
        None if cancel.is_none() || items < PARALLEL_MIN_ITEMS || a_len == 0 || b_len == 0 || out_len == 0 => {
            f(a, b, out)
        }
        None => {
            let n = CANCEL_BLOCK_ITEMS;
            for ((a, b), out) in a.chunks(n * a_len).zip(b.chunks(n * b_len)).zip(out.chunks_mut(n * out_len)) {
                if raised(&cancel) {
                    return;
                }
                f(a, b, out);
            }
        }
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
                .for_each(|((a, b), out)| {
                    if !raised(&cancel) {
                        f(a, b, out)
                    }
                });
        }),
    }
}

/// [`zip3`], and below [`PARALLEL_MIN_ITEMS`] items also split over the
/// pool when every thread gets at least `min_part` items: the calling thread
/// computes the first part while the pool's workers take the others.
///
/// For kernels whose items cost enough that a worker's wake-up is repaid by
/// `min_part` of them (the sphere-map kernel's `SPLIT_MIN_VERTICES`, where
/// the measurement is); a raised cancel flag skips the parts not yet
/// started, and a panic in any part reaches the caller once all have ended.
///
/// Only a call with no other call of this function in flight is split: when
/// several threads call at once (a threaded dask scheduler, say), each
/// already keeps a core busy, and splitting would put more threads to work
/// than there are cores (the caller computes a part, where a call handed to
/// the pool whole waits).
#[allow(clippy::too_many_arguments)]
pub fn zip3_split_small<T: Send + Sync, U: Send + Sync>(
    min_part: usize,
    a: &[T],
    a_len: usize,
    b: &[T],
    b_len: usize,
    out: &mut [U],
    out_len: usize,
    f: impl Fn(&[T], &[T], &mut [U]) + Sync + Send,
) {
    /// Calls of this function in flight, and the claim on one of them.
    static IN_FLIGHT: AtomicUsize = AtomicUsize::new(0);
    struct InFlight;
    impl Drop for InFlight {
        fn drop(&mut self) {
            IN_FLIGHT.fetch_sub(1, Ordering::Relaxed);
        }
    }
    let alone = IN_FLIGHT.fetch_add(1, Ordering::Relaxed) == 0;
    let _in_flight = InFlight;
    let items = out.len() / out_len.max(1);
    let min_part = min_part.max(1);
    if !alone || items >= PARALLEL_MIN_ITEMS || items < 2 * min_part || a_len == 0 || b_len == 0 || out_len == 0 {
        return zip3(a, a_len, b, b_len, out, out_len, f);
    }
    let Some(pool) = pool_always() else { return zip3(a, a_len, b, b_len, out, out_len, f) };
    let parts = pool.current_num_threads().min(items / min_part);
    // Parts of whole vectors of every backend (a multiple of 64 items).
    let part = items.div_ceil(parts).next_multiple_of(64);
    let cancel = current_cancel();
    let (f, cancel) = (&f, &cancel);
    pool.in_place_scope(|scope| {
        let mut chunks = a.chunks(part * a_len).zip(b.chunks(part * b_len)).zip(out.chunks_mut(part * out_len));
        let first = chunks.next();
        for ((a, b), out) in chunks {
            scope.spawn(move |_| {
                if !raised(cancel) {
                    f(a, b, out)
                }
            });
        }
        if let Some(((a, b), out)) = first {
            if !raised(cancel) {
                f(a, b, out)
            }
        }
    });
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
pub fn pool_always() -> Option<Arc<rayon::ThreadPool>> {
    if num_threads() <= 1 {
        return None;
    }
    POOL.read().unwrap_or_else(|e| e.into_inner()).pool.clone()
}

/// The pool, also when it has a single thread: for a caller that hands a
/// whole call to a worker (the bindings, which poll for signals meanwhile).
/// A long-lived worker, rather than a thread per call, keeps the
/// allocator's memory warm: with a fresh thread per render the page faults
/// of its buffers were a few percent of a 256k-triangle render.
pub fn worker_pool() -> Option<Arc<rayon::ThreadPool>> {
    num_threads();
    POOL.read().unwrap_or_else(|e| e.into_inner()).pool.clone()
}

/// [`map_tasks`] for the one long stage of a call: under [`with_progress`]
/// its tasks are counted, so that the caller can show how far it has come.
///
/// # Errors
/// As [`map_tasks`].
pub fn map_tasks_counted<T: Send>(tasks: usize, f: impl Fn(usize) -> T + Sync + Send) -> Result<Vec<T>, Cancelled> {
    let Some(progress) = PROGRESS.with(|c| c.borrow().clone()) else { return map_tasks(tasks, f) };
    progress.total.fetch_add(tasks, Ordering::Relaxed);
    map_tasks(tasks, |i| {
        let r = f(i);
        progress.done.fetch_add(1, Ordering::Relaxed);
        r
    })
}

/// `f(0), f(1), ..., f(tasks - 1)` on the pool, balanced dynamically (a
/// thread that finishes early takes the next task), results in task order.
///
/// On one thread the tasks run in order on the calling thread.
///
/// # Errors
/// [`Cancelled`] when the cancel flag was raised before every task ran.
pub fn map_tasks<T: Send>(tasks: usize, f: impl Fn(usize) -> T + Sync + Send) -> Result<Vec<T>, Cancelled> {
    let cancel = current_cancel();
    let task = |i| if raised(&cancel) { None } else { Some(f(i)) };
    // The results are written into slots made before any task runs: rayon's
    // collect allocates as its splits finish, when the tasks' own buffers
    // may have taken the memory left, and a failed allocation there aborts.
    let mut slots: Vec<Option<T>> = Vec::with_capacity(tasks);
    match pool_always() {
        None => slots.extend((0..tasks).map(task)),
        Some(pool) => {
            slots.resize_with(tasks, || None);
            pool.install(|| slots.par_iter_mut().enumerate().for_each(|(i, slot)| *slot = task(i)));
        }
    }
    if slots.iter().any(Option::is_none) {
        return Err(Cancelled);
    }
    let mut done = Vec::with_capacity(tasks);
    done.extend(slots.into_iter().flatten());
    Ok(done)
}

/// Runs `f(first, chunk)` over consecutive chunks of `chunk` items of
/// `data` on the pool; `first` is the index of the chunk's first item.
/// Runs on the calling thread when there are fewer than
/// [`PARALLEL_MIN_ITEMS`] items. A raised cancel flag skips the chunks not
/// yet started.
pub fn for_each_chunk_mut<T: Send>(data: &mut [T], chunk: usize, f: impl Fn(usize, &mut [T]) + Sync + Send) {
    let chunk = chunk.max(1);
    let cancel = current_cancel();
    match pool_for(data.len()) {
        None if cancel.is_none() || data.len() < PARALLEL_MIN_ITEMS => f(0, data),
        None => {
            for (i, c) in data.chunks_mut(chunk).enumerate() {
                if raised(&cancel) {
                    return;
                }
                f(i * chunk, c);
            }
        }
        Some(pool) => pool.install(|| {
            data.par_chunks_mut(chunk).enumerate().for_each(|(i, c)| {
                if !raised(&cancel) {
                    f(i * chunk, c)
                }
            });
        }),
    }
}

/// Two levels of tasks: each of `groups` is turned by `split(g, group)`
/// into items on the thread that takes it, and each `chunk`-long chunk of
/// those items is then a task of its own, `f(g, i, chunk_i)`; on the pool
/// whenever it has more than one thread, balanced dynamically (a thread
/// that runs out of groups takes chunks from another's).
///
/// This is how the rasterizer cuts its frame: a row of tiles is split into
/// the tiles' row segments by whichever thread takes it, so that no serial
/// pass over the whole frame precedes the tiles.
///
/// # Errors
/// [`Cancelled`] when the cancel flag was raised before every chunk ran;
/// otherwise `Ok` of the first error of `split` or `f` met, if any (which
/// one, when several fail, depends on the threads' timing). `Ok(Ok(()))`
/// means that every `split` and every `f` ran and returned `Ok`.
pub fn for_each_group_chunk_mut<G: Send, T: Send, E: Send>(
    groups: Vec<G>,
    split: impl Fn(usize, G) -> Result<Vec<T>, E> + Sync + Send,
    chunk: usize,
    f: impl Fn(usize, usize, &mut [T]) -> Result<(), E> + Sync + Send,
) -> Result<Result<(), E>, Cancelled> {
    let chunk = chunk.max(1);
    let cancel = current_cancel();
    let pool = pool_always();
    let group = |(g, group): (usize, G)| -> Option<Result<(), E>> {
        if raised(&cancel) {
            return None;
        }
        let mut items = match split(g, group) {
            Ok(items) => items,
            Err(e) => return Some(Err(e)),
        };
        let task = |(i, c): (usize, &mut [T])| if raised(&cancel) { None } else { Some(f(g, i, c)) };
        match pool {
            None => items.chunks_mut(chunk).enumerate().map(task).collect(),
            // Already on the pool: these tasks join the groups' there.
            Some(_) => items.par_chunks_mut(chunk).with_max_len(1).enumerate().map(task).collect(),
        }
    };
    let done: Option<Result<(), E>> = match &pool {
        None => groups.into_iter().enumerate().map(group).collect(),
        // One group or chunk per task: rayon would otherwise split the
        // ranges in halves, and a heavy half could keep one thread busy alone.
        Some(pool) => pool.install(|| groups.into_par_iter().with_max_len(1).enumerate().map(group).collect()),
    };
    done.ok_or(Cancelled)
}
