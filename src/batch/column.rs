//! [`Column`]: one component of a host structure-of-arrays state, a slice of `f32` that
//! starts at its own offset in the cache.

use std::ops::{Deref, DerefMut};

/// Bytes between the starts of two consecutive components' data modulo 4 KiB: one
/// cache line.
const STAGGER_FLOATS: usize = 16;
/// The shortest column that is staggered: 128 KiB, from where the C allocator maps each
/// allocation at a page boundary.
const STAGGER_FROM: usize = 32 * 1024;
/// Distinct start offsets: one per L1 set of a 4 KiB way (64 lines of 64 bytes).
const STAGGER_SLOTS: usize = 64;

/// One component of a host structure-of-arrays (`pos[0]` of every drone, say): `len`
/// values that read and write as a `[f32]` (`Deref`), kept in an allocation where a long
/// column's data start `slot` cache lines in.
///
/// Why the offset: the step reads and writes the same drones of every component at once
/// (a lane group: one cache line of each of the ~35 arrays of state, metrics and
/// status). An allocation of more than 128 KiB is, with the C allocator, a fresh memory
/// mapping, so without an offset every component of a large batch starts at the same
/// address modulo the 4 KiB page, and a group's ~35 lines all fall in the same L1 set
/// (8 ways on a Zen 3, 12 on a Zen 5): they evict each other within the group. A
/// learning loop's `step(1)`, which streams every array once per call, ran 1.7× slower
/// on such a batch than with staggered arrays (AMD EPYC, Zen 5, 65 536 drones, Euler:
/// 7.2e7 against 1.22e8 drone-steps/s).
#[derive(Clone, Default)]
pub struct Column {
    buf: Vec<f32>,
    start: usize,
}

impl Column {
    /// `len` zeros; from 128 KiB on, starting `slot % 64` cache lines into the
    /// allocation (consecutive slots for the components of one structure, so that their
    /// data fall in distinct L1 sets). Shorter columns come from the allocator's heap,
    /// already at staggered addresses, and staggering them as well measured slower
    /// (Zen 5, 1 024–4 096 drones in lockstep, up to 15 %).
    pub fn zeros(len: usize, slot: usize) -> Self {
        let start = if len >= STAGGER_FROM { (slot % STAGGER_SLOTS) * STAGGER_FLOATS } else { 0 };
        Column { buf: vec![0.0; start + len], start }
    }

    /// The zero columns of one structure's components, in order: each call gives the next
    /// slot, from `first` on.
    pub(crate) fn zeros_in_slots(len: usize, first: usize) -> impl FnMut() -> Column {
        let mut slot = first;
        move || {
            slot += 1;
            Column::zeros(len, slot - 1)
        }
    }
}

impl From<Vec<f32>> for Column {
    /// The values of `values`, at the start of their allocation.
    fn from(values: Vec<f32>) -> Self {
        Column { buf: values, start: 0 }
    }
}

impl Deref for Column {
    type Target = [f32];
    #[inline]
    fn deref(&self) -> &[f32] {
        self.buf.get(self.start..).unwrap_or_default()
    }
}

impl DerefMut for Column {
    #[inline]
    fn deref_mut(&mut self) -> &mut [f32] {
        self.buf.get_mut(self.start..).unwrap_or_default()
    }
}

impl std::fmt::Debug for Column {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.deref().fmt(f)
    }
}

impl PartialEq for Column {
    /// The same values (wherever they start).
    fn eq(&self, other: &Self) -> bool {
        self.deref() == other.deref()
    }
}

impl<'a> IntoIterator for &'a Column {
    type Item = &'a f32;
    type IntoIter = std::slice::Iter<'a, f32>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<'a> IntoIterator for &'a mut Column {
    type Item = &'a mut f32;
    type IntoIter = std::slice::IterMut<'a, f32>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter_mut()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_read_as_their_values_and_long_ones_start_on_distinct_lines() {
        let n = STAGGER_FROM;
        let mut a = Column::zeros(n, 0);
        let mut b = Column::zeros(n, 1);
        a[n - 1] = 2.0;
        b[0] = 3.0;
        assert_eq!((a.len(), b.len()), (n, n));
        assert_eq!((a[n - 1], b[0], a.iter().sum::<f32>()), (2.0, 3.0, 2.0));
        // Long columns start `slot % 64` lines into their allocations, short ones at 0.
        let line = |c: &Column| (c.as_ptr() as usize - c.buf.as_ptr() as usize) / 64;
        assert_eq!((line(&a), line(&b), line(&Column::zeros(n, 65))), (0, 1, 1));
        assert_eq!(line(&Column::zeros(n - 1, 5)), 0);
        assert_eq!(Column::from(vec![1.0, 2.0]), {
            let mut c = Column::zeros(2, 7);
            c.copy_from_slice(&[1.0, 2.0]);
            c
        });
        assert_eq!(format!("{:?}", Column::from(vec![1.0])), "[1.0]");
        // A structure's columns take consecutive slots.
        let mut next = Column::zeros_in_slots(n, 62);
        let lines: Vec<usize> = (0..3).map(|_| line(&next())).collect();
        assert_eq!(lines, [62, 63, 0]);
    }
}
