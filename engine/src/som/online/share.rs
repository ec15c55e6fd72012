//! What the online trainer's two threads share: the board of dot products, norms and best
//! nodes each writes for the other, and the barrier between them.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use super::BATCH;
use crate::bmu::LANES;

/// Rows of the board: two sets of [`BATCH`] rows of dot products (one row per sample, by
/// the batch's parity), the norms, and two rows of best nodes (by parity).
const ROWS: usize = 2 * BATCH + 3;

/// The values the threads show each other, a row per kind of value with a block per map
/// block. Each thread writes its own blocks, in a cache-line-aligned region of its own (no
/// line is written by both), and the other reads them after the barrier that follows.
pub(super) struct Board {
    cells: Box<[UnsafeCell<f32>]>,
    /// Where the aligned values start in `cells`.
    start: usize,
    threads: usize,
    /// Blocks of each thread's region.
    per: usize,
    /// (thread, its block) of each of the map's blocks.
    place: Vec<(usize, usize)>,
}

// SAFETY: the cells are only reached through `put`, `read` and `get`, whose callers keep to
// the barrier protocol of `run`: no cell is written while another thread reads or writes it.
unsafe impl Sync for Board {}

impl Board {
    /// The row of the norms.
    pub(super) const NORMS: usize = 2 * BATCH;

    /// A board for the map's blocks dealt out as `owners` says (thread t holds the map's
    /// blocks `owners[t]`, in order).
    pub(super) fn new(owners: &[Vec<usize>]) -> Board {
        let per = owners.iter().map(Vec::len).max().unwrap_or(0);
        let mut place = vec![(0, 0); owners.iter().map(Vec::len).sum()];
        for (t, own) in owners.iter().enumerate() {
            for (lb, &b) in own.iter().enumerate() {
                place[b] = (t, lb);
            }
        }
        let len = ROWS * owners.len() * per * LANES + 16;
        let cells: Box<[UnsafeCell<f32>]> = (0..len).map(|_| UnsafeCell::new(0.0)).collect();
        let base = cells.as_ptr() as usize;
        Board {
            start: (base.next_multiple_of(64) - base) / 4,
            cells,
            threads: owners.len(),
            per,
            place,
        }
    }

    /// The row of sample `j`'s dot products in set `parity`.
    pub(super) fn dots_row(parity: usize, j: usize) -> usize {
        parity * BATCH + j
    }

    /// The row of the best nodes of the batches of parity `parity`.
    pub(super) fn bmus_row(parity: usize) -> usize {
        2 * BATCH + 1 + parity
    }

    /// Where block `lb` of thread `me`'s region of row `row` starts.
    fn at(&self, row: usize, me: usize, lb: usize) -> usize {
        self.start + ((row * self.threads + me) * self.per + lb) * LANES
    }

    /// Asks for thread `me`'s lines of rows `rows` for writing: the other core read them
    /// last, and one at a time each write would wait for it to give its copy up.
    pub(super) fn prepare(&self, rows: std::ops::Range<usize>, me: usize, blocks: usize) {
        #[cfg(target_arch = "x86_64")]
        for row in rows {
            let at = self.at(row, me, 0);
            for line in 0..blocks * LANES / 16 {
                let p = self.cells[at + 16 * line..].as_ptr().cast::<i8>();
                // SAFETY: a prefetch has no effect on memory; the address is in bounds.
                unsafe {
                    std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_ET0 }>(p)
                };
            }
        }
    }

    /// Writes `v` as thread `me`'s block `lb` of row `row`.
    ///
    /// # Safety
    /// No other thread reads or writes these cells until the next barrier.
    pub(super) unsafe fn put(&self, row: usize, me: usize, lb: usize, v: &[f32; LANES]) {
        let cells = &self.cells[self.at(row, me, lb)..][..LANES];
        // SAFETY: `UnsafeCell<f32>` has the layout of f32 and the range is in bounds (the
        // slice above); the caller rules out other access to it.
        unsafe {
            std::ptr::copy_nonoverlapping(v.as_ptr(), UnsafeCell::raw_get(cells.as_ptr()), LANES)
        }
    }

    /// Thread `me`'s block `lb` of row `row`.
    ///
    /// # Safety
    /// No thread writes these cells meanwhile.
    pub(super) unsafe fn get(&self, row: usize, me: usize, lb: usize) -> [f32; LANES] {
        let cells = &self.cells[self.at(row, me, lb)..][..LANES];
        let mut v = [0f32; LANES];
        // SAFETY: as in `put`; the caller rules out writes meanwhile.
        unsafe {
            std::ptr::copy_nonoverlapping(
                UnsafeCell::raw_get(cells.as_ptr()),
                v.as_mut_ptr(),
                LANES,
            )
        }
        v
    }

    /// Copies row `row` of every thread to `out`, in the map's block order.
    ///
    /// # Safety
    /// No thread writes the row meanwhile.
    pub(super) unsafe fn read(&self, row: usize, out: &mut [f32]) {
        // Ask for every line first: most were written by the other core, and one at a time
        // each is a round trip between the cores.
        #[cfg(target_arch = "x86_64")]
        for &(t, lb) in &self.place {
            let at = self.at(row, t, lb);
            for line in 0..LANES / 16 {
                let p = self.cells[at + 16 * line..].as_ptr().cast::<i8>();
                // SAFETY: a prefetch has no effect on memory; the address is in bounds.
                unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p) };
            }
        }
        for (o, &(t, lb)) in out.as_chunks_mut::<LANES>().0.iter_mut().zip(&self.place) {
            // SAFETY: the caller rules out writes meanwhile.
            *o = unsafe { self.get(row, t, lb) };
        }
    }
}

/// Two threads' barrier, carrying a value each way: each publishes a value for its k-th
/// meeting and waits for the other's. Slots alternate by parity, so a thread that runs
/// ahead cannot overwrite a value its partner has not read yet.
pub(super) struct Exchange {
    /// One per thread, written only by it.
    sides: [Published; 2],
    /// Set when a thread leaves early (cancelled, or unwinding), so its partner stops waiting.
    gone: AtomicBool,
}

/// A thread's published values and step count, on cache lines of their own: were both
/// threads' on one line, each write would also take it from the partner spinning on it.
#[derive(Default)]
#[repr(align(128))]
struct Published {
    slots: [AtomicU64; 2],
    step: AtomicU64,
}

impl Exchange {
    pub(super) fn new() -> Exchange {
        Exchange {
            sides: Default::default(),
            gone: AtomicBool::new(false),
        }
    }

    /// Thread `me`'s `k`-th exchange: publishes `value`, returns the partner's, or `None`
    /// if the partner has left.
    fn swap(&self, me: usize, k: u64, value: u64) -> Option<u64> {
        let (mine, theirs) = (&self.sides[me], &self.sides[1 - me]);
        mine.slots[(k % 2) as usize].store(value, Ordering::Relaxed);
        mine.step.store(k + 1, Ordering::Release);
        let mut spins = 0u32;
        while theirs.step.load(Ordering::Acquire) <= k {
            if self.gone.load(Ordering::Acquire) {
                return None;
            }
            spins += 1;
            if spins < 1 << 14 {
                std::hint::spin_loop();
            } else {
                // The partner is not running (a busy machine): let it.
                std::thread::yield_now();
            }
        }
        Some(theirs.slots[(k % 2) as usize].load(Ordering::Relaxed))
    }
}

/// One thread's end of an [`Exchange`], counting its exchanges; dropping it (however the
/// thread leaves) marks the exchange as abandoned.
pub(super) struct Side<'a> {
    exchange: &'a Exchange,
    me: usize,
    k: std::cell::Cell<u64>,
}

impl<'a> Side<'a> {
    pub(super) fn new(exchange: &'a Exchange, me: usize) -> Side<'a> {
        Side {
            exchange,
            me,
            k: std::cell::Cell::new(0),
        }
    }

    /// The next exchange: publishes `value`, returns the partner's (`None`: it has left).
    pub(super) fn swap(&self, value: u64) -> Option<u64> {
        let k = self.k.get();
        self.k.set(k + 1);
        self.exchange.swap(self.me, k, value)
    }
}

impl Drop for Side<'_> {
    fn drop(&mut self) {
        self.exchange.gone.store(true, Ordering::Release);
    }
}
