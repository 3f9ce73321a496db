//! The structured per-tick solve allocates nothing after construction.

// Numerical kernels index several arrays in step; index loops read better
// there. `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use lmpc_walking::cache::State;
use lmpc_walking::sim::{Scenario, Variant};
use lmpc_walking::structured::StructuredMpc;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn structured_tick_is_allocation_free() {
    let scn = Scenario::default_walk();
    let cache = lmpc_walking::sim::cache_for(&scn).unwrap();
    let table = scn.table();
    let lipm = cache.lipm;
    for v in [
        Variant::StructuredColdExact,
        Variant::StructuredWarmExact,
        Variant::StructuredWarm2Iter,
    ] {
        let mut s = StructuredMpc::new(cache.clone(), v.options().unwrap());
        let mut state: State = [[0.0; 3]; 2];
        let before = ALLOCS.load(Ordering::Relaxed);
        for tick in 0..300 {
            if tick == 150 {
                state[0][1] += 0.1;
                state[1][1] += 0.1;
            }
            let out = s.solve(&table, tick, &state).unwrap();
            for ax in 0..2 {
                state[ax] = lipm.step(&state[ax], out.jerk[ax]);
            }
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "{}: {} allocations in 300 ticks",
            v.name(),
            after - before
        );
    }
}
