//! Where a render's time goes, stage by stage (for `benches/bench_stages.py`).
//!
//! Off by default. When [`set_enabled`] turned it on, [`super::render`]
//! reads the clock at each stage boundary and the tile stage sums, over
//! every thread, the time its tiles spend rasterizing (setup and the depth
//! and attribute passes) and shading (perspective division, the texture
//! lookups, the tile's copy-out); [`last`] gives the figures of the last
//! render that finished. A clock read costs some 20 ns and happens a few
//! times per tile, so the figures cost what they measure, not more.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Seconds spent in each stage of one render.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stages {
    /// Checking the options and the mesh's indices.
    pub check: f64,
    /// The sphere map into 8-bit texels with its disk mask (zero when a
    /// prepared texture was given).
    pub texture: f64,
    /// The vertex stage: clip and window positions, outcodes, texture
    /// coordinates or eye-space attributes.
    pub vertex: f64,
    /// Binning to tiles, clipping included (wall clock).
    pub bin: f64,
    /// The tile stage (wall clock): setup, rasterizing, shading.
    pub tiles: f64,
    /// CPU seconds of the tile stage spent on setup and rasterizing, summed
    /// over threads.
    pub raster_cpu: f64,
    /// CPU seconds of the tile stage spent shading and copying tiles out,
    /// summed over threads.
    pub shade_cpu: f64,
    /// Tiles into the frame, box filter, row flip.
    pub resolve: f64,
    /// The whole of [`super::render`].
    pub total: f64,
}

static ENABLED: AtomicBool = AtomicBool::new(false);
static RASTER_NS: AtomicU64 = AtomicU64::new(0);
static SHADE_NS: AtomicU64 = AtomicU64::new(0);
static LAST: Mutex<Option<Stages>> = Mutex::new(None);

/// Turns the stage clocks on or off.
pub fn set_enabled(on: bool) {
    ENABLED.store(on, Ordering::Relaxed);
}

/// Whether the stage clocks are on.
#[inline]
pub fn enabled() -> bool {
    ENABLED.load(Ordering::Relaxed)
}

/// The stages of the last render that finished while the clocks were on.
pub fn last() -> Option<Stages> {
    *LAST.lock().unwrap_or_else(|e| e.into_inner())
}

/// The clock of one render: laps between stage boundaries.
pub(crate) struct Clock {
    start: Instant,
    lap: Instant,
    pub stages: Stages,
}

impl Clock {
    /// A running clock, or `None` when profiling is off.
    pub fn start() -> Option<Clock> {
        if !enabled() {
            return None;
        }
        RASTER_NS.store(0, Ordering::Relaxed);
        SHADE_NS.store(0, Ordering::Relaxed);
        let now = Instant::now();
        Some(Clock { start: now, lap: now, stages: Stages::default() })
    }

    /// The seconds since the last lap, and a new lap.
    pub fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let s = (now - self.lap).as_secs_f64();
        self.lap = now;
        s
    }

    /// Records the render's figures as the last ones.
    pub fn finish(mut self) {
        self.stages.total = self.start.elapsed().as_secs_f64();
        self.stages.raster_cpu = RASTER_NS.load(Ordering::Relaxed) as f64 * 1e-9;
        self.stages.shade_cpu = SHADE_NS.load(Ordering::Relaxed) as f64 * 1e-9;
        *LAST.lock().unwrap_or_else(|e| e.into_inner()) = Some(self.stages);
    }
}

/// A tile's start time, when profiling is on.
#[inline(always)]
pub(crate) fn tile_start() -> Option<Instant> {
    enabled().then(Instant::now)
}

/// Adds the time since `since` to the tile stage's rasterizing (or, with
/// `shade`, shading) total, and returns the time now.
#[inline(always)]
pub(crate) fn tile_lap(since: Option<Instant>, shade: bool) -> Option<Instant> {
    let since = since?;
    let now = Instant::now();
    let ns = (now - since).as_nanos() as u64;
    if shade { &SHADE_NS } else { &RASTER_NS }.fetch_add(ns, Ordering::Relaxed);
    Some(now)
}
