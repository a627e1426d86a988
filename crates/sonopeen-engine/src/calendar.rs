//! The event calendar: a complete binary tournament tree over the particles.
//!
//! Each particle owns exactly one entry, the time of its earliest predicted event. Leaf i
//! holds particle i; every internal node holds the (time, particle) of whichever of its two
//! children fires first, so the root is the next event of the whole system. Changing one
//! particle's time replays the tournament along one root path: O(log N), with no
//! allocation and no stale entries to skip. The replay always runs to the root, with a
//! conditional move at each level: cheaper than the branches of an early exit, which
//! mispredicted as often as they saved a level. Nodes store the time next to the index, so
//! each level costs one comparison of adjacent memory rather than two indirect loads.
//!
//! Ties are broken by the smaller *identity* of the particle (its index in the
//! configuration), which makes the order of simultaneous events, and so the whole
//! trajectory, deterministic, whatever order the engine keeps the particles in memory
//! (leaf i is the particle in slot i, which renumbering changes; its identity does not).

#[derive(Clone, Copy, Debug)]
struct Entry {
    time: f64,
    /// The leaf: where the particle is held now.
    index: u32,
    /// The particle's identity, which breaks ties (it fills the padding of the entry).
    id: u32,
}

/// `a` if `pick`, else `b`, by conditional moves: the time goes through its bits, since
/// x86 has no conditional move for a floating-point register and LLVM would branch.
#[inline(always)]
fn select(pick: bool, a: Entry, b: Entry) -> Entry {
    use std::hint::select_unpredictable as cmov;
    Entry {
        time: f64::from_bits(cmov(pick, a.time.to_bits(), b.time.to_bits())),
        index: cmov(pick, a.index, b.index),
        id: cmov(pick, a.id, b.id),
    }
}

impl Entry {
    /// Whether `self` fires before `other` (earlier time, then smaller identity).
    #[inline(always)]
    fn before(self, other: Entry) -> bool {
        // Without short-circuit, so that it stays one flag for the select.
        (self.time < other.time) | ((self.time == other.time) & (self.id < other.id))
    }
}

/// Tournament tree of event times, one per particle.
#[derive(Clone, Debug)]
pub struct Calendar {
    /// Number of leaves, a power of two ≥ the number of particles.
    leaves: usize,
    /// `node[n]` is the winner of the subtree rooted at n (root = 1; leaves from `leaves`).
    node: Vec<Entry>,
}

impl Calendar {
    /// A calendar for `n` particles, every time initially +∞, particle i in leaf i.
    pub fn new(n: usize) -> Calendar {
        Calendar::from_leaves(n, |i| (f64::INFINITY, i as u32))
    }

    /// A calendar whose leaf i holds `leaf(i)`: (time, identity).
    pub fn from_leaves(n: usize, leaf: impl Fn(usize) -> (f64, u32)) -> Calendar {
        let leaves = n.max(1).next_power_of_two();
        let mut node = vec![Entry { time: f64::INFINITY, index: 0, id: u32::MAX }; 2 * leaves];
        for i in 0..leaves {
            let (time, id) = if i < n { leaf(i) } else { (f64::INFINITY, u32::MAX) };
            node[leaves + i] = Entry { time, index: i as u32, id };
        }
        for n in (1..leaves).rev() {
            let (l, r) = (node[2 * n], node[2 * n + 1]);
            node[n] = if r.before(l) { r } else { l };
        }
        Calendar { leaves, node }
    }

    /// Sets the event time of the particle in leaf i, whose identity is `id`.
    #[inline]
    pub fn set(&mut self, i: usize, id: u32, t: f64) {
        let mut n = self.leaves + i;
        let mut win = Entry { time: t, index: i as u32, id };
        self.node[n] = win;
        while n > 1 {
            let sibling = self.node[n ^ 1];
            // Which of two siblings fires first is a coin toss, which a branch would
            // mispredict half the time: a conditional move instead.
            win = select(sibling.before(win), sibling, win);
            n >>= 1;
            self.node[n] = win;
        }
    }

    /// The leaf whose event fires next, and its time.
    #[inline]
    pub fn next(&self) -> (usize, f64) {
        let e = self.node[1];
        (e.index as usize, e.time)
    }

    /// The event time in leaf i.
    #[inline]
    pub fn time(&self, i: usize) -> f64 {
        self.node[self.leaves + i].time
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn root_is_always_the_minimum() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in [1, 3, 4, 5, 16, 37, 70] {
            replay(&mut rng, n);
        }
    }

    fn replay(rng: &mut rand_chacha::ChaCha8Rng, n: usize) {
        let mut cal = Calendar::new(n);
        let mut t = vec![f64::INFINITY; n];
        for _ in 0..20_000 {
            let i = rng.random_range(0..n);
            let v: f64 = if rng.random_bool(0.1) {
                f64::INFINITY
            } else {
                // Coarse values, so that ties happen.
                rng.random_range(0..50) as f64
            };
            t[i] = v;
            // Identities in the reverse order of the leaves.
            cal.set(i, (n - 1 - i) as u32, v);
            let (j, tj) = cal.next();
            let m = t.iter().cloned().fold(f64::INFINITY, f64::min);
            assert_eq!(tj, m);
            assert_eq!(cal.time(i), v);
            if m.is_finite() {
                assert_eq!(t.iter().rposition(|&x| x == m).unwrap(), j, "ties go to the smaller identity");
            }
        }
    }
}
