//! A counting global allocator for the `no_alloc` tests of qp-core and
//! lmpc-walking, included by both with `#[path = ...] mod counting_alloc;`
//! (it declares the test crate's `#[global_allocator]`).
//!
//! It counts, per thread, the allocations made while that thread's counting
//! flag is up (tests run on parallel threads; each counts only its own):
//! `count_allocs` raises the flag around a closure. With `QP_ALLOC_TRACE=1`
//! in the environment, the first allocations inside a counted region print a
//! backtrace to stderr, which names the file and line that allocated.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
    static IN_TRACE: Cell<bool> = const { Cell::new(false) };
}

/// Backtraces printed so far (capped, they are long).
static TRACES: AtomicUsize = AtomicUsize::new(0);
static TRACE: OnceLock<bool> = OnceLock::new();

fn note_alloc() {
    // `try_with`: thread-locals may be gone while a thread shuts down.
    let counting = COUNTING.try_with(|c| c.get()).unwrap_or(false);
    if !counting {
        return;
    }
    let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    let reentrant = IN_TRACE.try_with(|t| t.replace(true)).unwrap_or(true);
    if reentrant {
        return;
    }
    // The trace itself allocates: not counted (COUNTING is dropped around it).
    let _ = COUNTING.try_with(|c| c.set(false));
    let trace = *TRACE.get_or_init(|| std::env::var_os("QP_ALLOC_TRACE").is_some());
    if trace && TRACES.fetch_add(1, Ordering::Relaxed) < 4 {
        let bt = std::backtrace::Backtrace::force_capture();
        eprintln!("allocation inside a counted region:\n{bt}");
    }
    let _ = COUNTING.try_with(|c| c.set(true));
    let _ = IN_TRACE.try_with(|t| t.set(false));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_alloc();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_alloc();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_alloc();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Run `f` and return its result with the number of heap allocations
/// (alloc, alloc_zeroed and realloc) this thread made inside it.
pub fn count_allocs<T>(f: impl FnOnce() -> T) -> (T, usize) {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    (out, COUNT.with(|c| c.get()))
}

/// Runs in each test crate that includes this file.
#[test]
fn no_alloc_counter_sees_allocations() {
    // The counter must see an allocation, or every test below proves nothing.
    let (v, count) = count_allocs(|| std::hint::black_box(vec![1.0f64; 17]));
    assert_eq!(v.len(), 17);
    assert!(count >= 1, "counting allocator missed a Vec allocation");
    let (_, none) = count_allocs(|| std::hint::black_box(3 + 4));
    assert_eq!(none, 0);
}
