//! The setup's buffers: filled through `malloc`, and grouped so that a
//! solver for a small QP is a few dozen allocations, not a hundred.
//!
//! A one-shot solve builds its whole solver and drops it again, so on small
//! QPs the allocator is a large share of the time. Two properties of
//! glibc's allocator set the rules here: `calloc` (what `vec![0.0; k]`
//! calls, zero being all zero bits) never takes a chunk from the
//! per-thread cache, and that cache keeps seven free chunks per size
//! class, while most buffers of a solver have one of two lengths (`n` and
//! the number of LDP rows). Beyond the cache, allocation and release go
//! through glibc's bins, and a large request sweeps the fast bins.

use std::ops::Range;

/// `len` copies of `value`, through `malloc` (see the module docs): for
/// a small buffer, where `vec![value; len]` would call `calloc` for a
/// zero value. Large matrices keep `vec!`: `calloc` may hand out fresh
/// zeroed pages without writing them.
pub(crate) fn filled<T: Copy>(value: T, len: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(len);
    // Opaque to the optimiser, so that `malloc` and the fill are not
    // folded back into `calloc`.
    v.resize(len, std::hint::black_box(value));
    v
}

/// `K` buffers of `T`, of lengths fixed at construction, in one
/// allocation: buffer `k` is `get(k)`; `parts_mut` borrows all of them at
/// once.
#[derive(Debug, Clone)]
pub(crate) struct Slab<T, const K: usize> {
    data: Vec<T>,
    /// End of each buffer in `data`.
    ends: [usize; K],
}

impl<T: Copy, const K: usize> Slab<T, K> {
    /// The buffers of lengths `lens`, every entry `value`.
    pub(crate) fn new(value: T, lens: [usize; K]) -> Self {
        let mut ends = [0; K];
        let mut total = 0;
        for (end, len) in ends.iter_mut().zip(lens) {
            total += len;
            *end = total;
        }
        Slab {
            data: filled(value, total),
            ends,
        }
    }

    #[inline(always)]
    fn range(&self, k: usize) -> Range<usize> {
        let start = if k == 0 { 0 } else { self.ends[k - 1] };
        start..self.ends[k]
    }

    /// Buffer `k`.
    #[inline(always)]
    pub(crate) fn get(&self, k: usize) -> &[T] {
        &self.data[self.range(k)]
    }

    /// Buffer `k`, mutably.
    #[inline(always)]
    pub(crate) fn get_mut(&mut self, k: usize) -> &mut [T] {
        let r = self.range(k);
        &mut self.data[r]
    }

    /// Every buffer, in order.
    #[inline(always)]
    pub(crate) fn parts(&self) -> [&[T]; K] {
        std::array::from_fn(|k| self.get(k))
    }

    /// Every buffer, mutably, in order.
    #[inline(always)]
    pub(crate) fn parts_mut(&mut self) -> [&mut [T]; K] {
        let mut rest: &mut [T] = &mut self.data;
        let mut start = 0;
        let ends = self.ends;
        std::array::from_fn(|k| {
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(ends[k] - start);
            start = ends[k];
            rest = tail;
            head
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_are_disjoint_and_sized() {
        let mut s: Slab<f64, 3> = Slab::new(1.5, [2, 0, 3]);
        assert_eq!((s.get(0).len(), s.get(1).len(), s.get(2).len()), (2, 0, 3));
        assert!(s.get(2).iter().all(|&x| x == 1.5));
        let [a, b, c] = s.parts_mut();
        a.copy_from_slice(&[1.0, 2.0]);
        assert!(b.is_empty());
        c.copy_from_slice(&[3.0, 4.0, 5.0]);
        s.get_mut(0)[1] = -2.0;
        assert_eq!(s.get(0), &[1.0, -2.0]);
        assert_eq!(s.get(2), &[3.0, 4.0, 5.0]);
        assert_eq!(filled(7u8, 4), vec![7u8; 4]);
    }
}
