//! Fixed-tree parallel loops over particle ranges that hand each leaf task
//! its own pieces of several mutable arrays at once: per-particle arrays
//! ([`Rows`], `stride` entries per particle) and per-pair arrays in the
//! neighbour list's CSR layout ([`Pairs`], particle i owns entries
//! `start[i]..start[i+1]`). The split points depend only on the particle
//! count (the same tree as [`crate::dem::rows`]), so a reduction combined
//! in this tree gives the same bits for any thread count.

use crate::dem::rows::GRAIN;

/// A bundle of mutable array pieces that can be cut after `rows` particles
/// which own `pairs` pair entries.
pub trait Split: Sized + Send {
    fn split(self, rows: usize, pairs: usize) -> (Self, Self);
}

/// A per-particle array with `.1` entries per particle.
pub struct Rows<'a, T>(pub &'a mut [T], pub usize);

/// A per-pair array in CSR order.
pub struct Pairs<'a, T>(pub &'a mut [T]);

impl<T: Send> Split for Rows<'_, T> {
    #[inline]
    fn split(self, rows: usize, _pairs: usize) -> (Self, Self) {
        let (a, b) = self.0.split_at_mut(rows * self.1);
        (Rows(a, self.1), Rows(b, self.1))
    }
}

impl<T: Send> Split for Pairs<'_, T> {
    #[inline]
    fn split(self, _rows: usize, pairs: usize) -> (Self, Self) {
        let (a, b) = self.0.split_at_mut(pairs);
        (Pairs(a), Pairs(b))
    }
}

macro_rules! split_tuple {
    ($($t:ident $v:ident),+) => {
        impl<$($t: Split),+> Split for ($($t,)+) {
            #[inline]
            fn split(self, rows: usize, pairs: usize) -> (Self, Self) {
                let ($($v,)+) = self;
                $(let $v = $v.split(rows, pairs);)+
                (($($v.0,)+), ($($v.1,)+))
            }
        }
    };
}

mod tuples {
    use super::Split;
    split_tuple!(A a, B b);
    split_tuple!(A a, B b, C c);
    split_tuple!(A a, B b, C c, D d);
    split_tuple!(A a, B b, C c, D d, E e, F f);
}

/// Run `f(lo, hi, pieces)` on leaf ranges of particles `lo..hi` (at most
/// GRAIN each) where `pieces` holds exactly the entries of those particles
/// (and of their pairs, for `start` the CSR row offsets; `None` when there
/// are no per-pair arrays), and combine leaf results with `combine` in the
/// fixed tree (left, right).
pub fn par_split<S, R, F, G>(start: Option<&[u32]>, lo: usize, hi: usize, s: S, f: &F, combine: &G) -> R
where
    S: Split,
    R: Send,
    F: Fn(usize, usize, S) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    if hi - lo <= GRAIN {
        return f(lo, hi, s);
    }
    let mid = (lo + hi) / 2;
    let pairs = start.map_or(0, |st| (st[mid] - st[lo]) as usize);
    let (s0, s1) = s.split(mid - lo, pairs);
    let (r0, r1) = rayon::join(|| par_split(start, lo, mid, s0, f, combine), || par_split(start, mid, hi, s1, f, combine));
    combine(r0, r1)
}
