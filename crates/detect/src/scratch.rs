//! Reused `f32` buffers for the image-sized planes of one detection.
//!
//! A detection allocates a handful of planes of the working level's size
//! (the downsampled level, the blur's intermediate and result, the corner
//! response). Fresh allocations of that size are served by the operating
//! system page by page, and on a virtual machine those page faults cost
//! about as much as the arithmetic on the planes. Each thread keeps the
//! buffers it released (a few, of bounded total size) for its next
//! requests instead.

use std::cell::RefCell;

/// At most this many buffers are kept per thread.
const MAX_KEPT: usize = 8;
/// Buffers are kept while the thread's total stays below this many floats
/// (64 MB).
const MAX_KEPT_FLOATS: usize = 16 << 20;

thread_local! {
    static POOL: RefCell<Vec<Vec<f32>>> = const { RefCell::new(Vec::new()) };
}

/// A buffer of `n` zeros, reusing a released one when there is one large
/// enough.
pub(crate) fn zeros(n: usize) -> Vec<f32> {
    let mut v = take(n);
    v.iter_mut().for_each(|x| *x = 0.0);
    v
}

/// A buffer of length `n` with unspecified contents (earlier values, or
/// zeros), for callers that write every element: reuses a released buffer
/// when there is one large enough.
pub(crate) fn take(n: usize) -> Vec<f32> {
    let reused = POOL
        .try_with(|p| {
            let mut p = p.try_borrow_mut().ok()?;
            // The smallest kept buffer that fits.
            let best = p
                .iter()
                .enumerate()
                .filter(|(_, b)| b.capacity() >= n)
                .min_by_key(|(_, b)| b.capacity())
                .map(|(i, _)| i);
            best.map(|i| p.swap_remove(i))
        })
        .ok()
        .flatten();
    match reused {
        Some(mut v) => {
            v.truncate(n);
            v.resize(n, 0.0);
            v
        }
        None => vec![0f32; n],
    }
}

/// Hands `v` back for reuse on this thread (dropped if the pool is full).
pub(crate) fn release(v: Vec<f32>) {
    if v.capacity() == 0 {
        return;
    }
    let _ = POOL.try_with(|p| {
        let Ok(mut p) = p.try_borrow_mut() else { return };
        let total: usize = p.iter().map(|b| b.capacity()).sum();
        if total + v.capacity() <= MAX_KEPT_FLOATS {
            if p.len() >= MAX_KEPT {
                // Make room by dropping the smallest.
                if let Some(i) = p.iter().enumerate().min_by_key(|(_, b)| b.capacity()).map(|(i, _)| i) {
                    p.swap_remove(i);
                }
            }
            p.push(v);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reused_buffers_are_zeroed() {
        let mut a = zeros(100);
        a.iter_mut().for_each(|x| *x = 7.0);
        release(a);
        let b = zeros(50);
        assert_eq!(b.len(), 50);
        assert!(b.iter().all(|&x| x == 0.0));
        let c = zeros(1000);
        assert_eq!(c.len(), 1000);
    }
}
