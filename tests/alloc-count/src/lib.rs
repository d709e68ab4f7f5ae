#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::backtrace::Backtrace;
use std::cell::Cell;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};

/// Threads that can be watched at once.
pub const SLOTS: usize = 8;

static WATCHED: [AtomicI32; SLOTS] = [const { AtomicI32::new(0) }; SLOTS];
static COUNTS: [AtomicU64; SLOTS] = [const { AtomicU64::new(0) }; SLOTS];
/// Whether a slot's first allocation has been seen, and its backtrace.
static SEEN: [AtomicBool; SLOTS] = [const { AtomicBool::new(false) }; SLOTS];
static FIRST: [Mutex<Option<String>>; SLOTS] = [const { Mutex::new(None) }; SLOTS];
/// Every allocation of every thread: shows the allocator is installed.
static TOTAL: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// This thread's id, once known (0: not yet).
    static TID: Cell<i32> = const { Cell::new(0) };
    /// This thread is taking a backtrace: its allocations are the instrument's own.
    static CAPTURING: Cell<bool> = const { Cell::new(false) };
}

/// The system allocator, counting the allocations of watched threads.
#[derive(Debug)]
pub struct CountingAllocator;

fn note() {
    TOTAL.fetch_add(1, Ordering::Relaxed);
    // a thread being torn down (its thread-locals gone) is not counted
    let Ok(tid) = TID.try_with(|t| {
        if t.get() == 0 {
            t.set(nix::unistd::gettid().as_raw());
        }
        t.get()
    }) else {
        return;
    };
    if CAPTURING.try_with(Cell::get).unwrap_or(true) {
        return;
    }
    for (i, w) in WATCHED.iter().enumerate() {
        if w.load(Ordering::Relaxed) == tid {
            COUNTS[i].fetch_add(1, Ordering::Relaxed);
            // not while panicking: the panic hook holds the backtrace lock
            if !SEEN[i].swap(true, Ordering::Relaxed) && !std::thread::panicking() {
                CAPTURING.set(true);
                let trace = Backtrace::force_capture().to_string();
                if let Ok(mut first) = FIRST[i].lock() {
                    *first = Some(trace);
                }
                CAPTURING.set(false);
            }
        }
    }
}

// SAFETY: every call goes to `System` with the caller's arguments unchanged; counting touches
// only atomics and a const-initialised thread-local `Cell`, which allocate nothing.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract for `alloc` is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: as `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: the caller's contract for `realloc` is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract for `dealloc` is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Whether [`CountingAllocator`] is the global allocator (it has seen an allocation).
pub fn is_active() -> bool {
    drop(std::hint::black_box(Box::new(0u64)));
    TOTAL.load(Ordering::Relaxed) > 0
}

/// A watched thread.
#[derive(Debug, Clone, Copy)]
pub struct Slot(usize);

impl Slot {
    /// Allocations the thread made since it was watched.
    pub fn count(self) -> u64 {
        COUNTS[self.0].load(Ordering::Relaxed)
    }

    /// The backtrace of the thread's first allocation since it was watched, if it made one.
    pub fn first(self) -> Option<String> {
        FIRST[self.0].lock().ok()?.clone()
    }
}

/// Count the allocations of the thread `tid` from now on; `None` when every slot is taken.
pub fn watch(tid: i32) -> Option<Slot> {
    for (i, w) in WATCHED.iter().enumerate() {
        // claimed with an id no thread has, cleared, then given the thread's id
        if w.compare_exchange(0, -1, Ordering::Relaxed, Ordering::Relaxed)
            .is_ok()
        {
            COUNTS[i].store(0, Ordering::Relaxed);
            if let Ok(mut first) = FIRST[i].lock() {
                *first = None;
            }
            SEEN[i].store(false, Ordering::Relaxed);
            w.store(tid, Ordering::Release);
            return Some(Slot(i));
        }
    }
    None
}

/// Stop counting `slot`'s thread (its slot is free again).
pub fn unwatch(slot: Slot) {
    WATCHED[slot.0].store(0, Ordering::Relaxed);
}

/// This thread's id.
pub fn this_thread() -> i32 {
    nix::unistd::gettid().as_raw()
}

/// The ids of this process's threads whose name starts with `prefix` (names are cut to 15
/// bytes).
pub fn threads_named(prefix: &str) -> Vec<i32> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    tasks
        .flatten()
        .filter(|t| {
            std::fs::read_to_string(t.path().join("comm"))
                .is_ok_and(|name| name.trim_end().starts_with(prefix))
        })
        .filter_map(|t| t.file_name().to_str()?.parse().ok())
        .collect()
}
