//! Allocation proof for the structured walking solve (the per-tick
//! `StructuredMpc::solve`): after setup, a whole closed loop of ticks (solve,
//! read the jerk, step the LIPM), a push included, makes no heap allocation,
//! from the first tick on, cold and warm, exact and iteration-limited.
//! `QP_ALLOC_TRACE=1` prints a backtrace of the first allocations.

use lmpc_walking::closed_loop::{cache_for, Scenario};
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::TickSolver;
use lmpc_walking::tick::{SolveOptions, Start};
use qp_core::{Mode, Status};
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
fn count_allocs<T>(f: impl FnOnce() -> T) -> (T, usize) {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    (out, COUNT.with(|c| c.get()))
}

#[test]
fn no_alloc_counter_sees_allocations() {
    // The counter must see an allocation, or every test below proves nothing.
    let (v, count) = count_allocs(|| std::hint::black_box(vec![1.0f64; 17]));
    assert_eq!(v.len(), 17);
    assert!(count >= 1, "counting allocator missed a Vec allocation");
    let (_, none) = count_allocs(|| std::hint::black_box(3 + 4));
    assert_eq!(none, 0);
}

fn check_walking(options: SolveOptions) {
    let scn = Scenario::default_walk();
    let cache = cache_for(&scn).expect("default scenario");
    let table = scn.table();
    let lipm = scn.lipm;
    let mut mpc = StructuredMpc::new(cache, options);
    let mut state = [[0.0f64; 3]; 2];
    let ticks = 300.min(scn.ticks());
    let mut worst = 0;
    let mut iterations = 0;
    for tick in 0..ticks {
        if tick == 150 {
            // A push: the warm start then has to remove and add rows.
            state[0][1] += 0.1;
            state[1][1] += 0.1;
        }
        let (out, count) = count_allocs(|| mpc.solve(&table, tick, &state));
        let out = out.unwrap_or_else(|e| panic!("{options:?} tick {tick}: {e}"));
        assert!(
            matches!(out.status, Status::Optimal | Status::IterationLimit),
            "{options:?} tick {tick}: {:?}",
            out.status
        );
        worst = worst.max(count);
        assert_eq!(
            count, 0,
            "{options:?} tick {tick}: solve allocated {count} times"
        );
        iterations += out.iterations;
        for (st, jerk) in state.iter_mut().zip(out.jerk) {
            *st = lipm.step(st, jerk);
        }
    }
    assert_eq!(worst, 0);
    assert!(
        iterations >= ticks,
        "{options:?}: only {iterations} iterations in {ticks} ticks"
    );
}

#[test]
fn no_alloc_walking_structured_cold_exact() {
    check_walking(SolveOptions {
        start: Start::Cold,
        mode: Mode::Exact,
        max_iter: None,
    });
}

#[test]
fn no_alloc_walking_structured_warm_exact() {
    check_walking(SolveOptions {
        start: Start::Warm,
        mode: Mode::Exact,
        max_iter: None,
    });
}

#[test]
fn no_alloc_walking_structured_warm_2iter() {
    check_walking(SolveOptions {
        start: Start::Warm,
        mode: Mode::AddOnly,
        max_iter: Some(2),
    });
}
