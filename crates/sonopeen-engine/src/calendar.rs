//! The event calendar: a complete binary tournament tree over the particles.
//!
//! Each particle owns exactly one entry, the time of its earliest predicted event. Leaf i
//! holds particle i; every internal node holds whichever of its two children fires first,
//! so the root is the next event of the whole system. Changing one particle's time
//! replays the tournament along one root path: O(log N), with no allocation, no stale
//! entries to skip and, unlike a binary heap, no positions to track.
//!
//! Ties are broken by the smaller particle index, which makes the order of simultaneous
//! events, and so the whole trajectory, deterministic.

/// Tournament tree of event times, one per particle.
#[derive(Clone, Debug)]
pub struct Calendar {
    /// Number of leaves, a power of two ≥ the number of particles.
    leaves: usize,
    /// Event time of each particle; padding leaves hold +∞.
    time: Vec<f64>,
    /// `node[n]` is the winning particle of the subtree rooted at n (n ≥ 1; root = 1).
    node: Vec<u32>,
}

impl Calendar {
    /// A calendar for `n` particles, every time initially +∞.
    pub fn new(n: usize) -> Calendar {
        let leaves = n.max(1).next_power_of_two();
        let time = vec![f64::INFINITY; leaves];
        let mut node = vec![0u32; 2 * leaves];
        for i in 0..leaves {
            node[leaves + i] = i as u32;
        }
        let mut cal = Calendar { leaves, time, node };
        for n in (1..leaves).rev() {
            cal.node[n] = cal.winner(cal.node[2 * n], cal.node[2 * n + 1]);
        }
        cal
    }

    #[inline(always)]
    fn winner(&self, a: u32, b: u32) -> u32 {
        let (ta, tb) = (self.time[a as usize], self.time[b as usize]);
        // a < b as indices in every call from the left/right children, so `<=` keeps the
        // smaller index on ties.
        if ta <= tb { a } else { b }
    }

    /// Sets particle i's event time.
    #[inline]
    pub fn set(&mut self, i: usize, t: f64) {
        self.time[i] = t;
        let mut n = (self.leaves + i) >> 1;
        while n >= 1 {
            let w = self.winner(self.node[2 * n], self.node[2 * n + 1]);
            if self.node[n] == w && w as usize != i {
                // The winner here was another particle and still is: nothing above changes.
                break;
            }
            self.node[n] = w;
            n >>= 1;
        }
    }

    /// The particle whose event fires next, and its time.
    #[inline]
    pub fn next(&self) -> (usize, f64) {
        let i = self.node[1] as usize;
        (i, self.time[i])
    }

    /// Particle i's event time.
    #[inline]
    pub fn time(&self, i: usize) -> f64 {
        self.time[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn root_is_always_the_minimum() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 37;
        let mut cal = Calendar::new(n);
        let mut t = vec![f64::INFINITY; n];
        for _ in 0..20_000 {
            let i = rng.random_range(0..n);
            let v: f64 = if rng.random_bool(0.1) { f64::INFINITY } else { rng.random_range(0.0..10.0) };
            t[i] = v;
            cal.set(i, v);
            let (j, tj) = cal.next();
            let m = t.iter().cloned().fold(f64::INFINITY, f64::min);
            assert_eq!(tj, m);
            if m.is_finite() {
                assert_eq!(t.iter().position(|&x| x == m).unwrap(), j, "ties go to the smaller index");
            }
        }
    }
}
