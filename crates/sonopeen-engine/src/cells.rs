//! The neighbour grid: cubic-ish cells at least one diameter wide, each holding the
//! spheres whose centres lie in it in a small contiguous array (a scan touches one cache
//! line per cell instead of chasing a linked list).
//!
//! With cells ≥ σ wide, two spheres can only touch if their cells are adjacent (27-cell
//! stencil), so a sphere's prediction scans its own and the 26 surrounding cells, and a
//! cell crossing scans only the 9 cells of the newly adjacent layer.
//!
//! Cells are addressed by *unbounded* integer coordinates `[i32; 3]` that follow a sphere
//! across periodic boundaries without wrapping its position; the list a cell belongs to is
//! the coordinate modulo the grid size. In the chamber the grid simply covers the volume
//! the centres can reach and has no wrap.

/// End-of-list marker.
pub const NIL: u32 = u32::MAX;

#[derive(Clone, Debug)]
pub struct Grid {
    /// Cells per axis.
    pub n: [i32; 3],
    /// Lower corner of cell (0, 0, 0).
    pub origin: [f64; 3],
    /// Cell width per axis (≥ σ).
    pub width: [f64; 3],
    /// Periodic in all three axes (the validation box) or bounded (the chamber).
    pub periodic: bool,
    /// Slots per cell.
    cap: usize,
    /// `members[cell * cap ..][..count[cell]]` are the spheres in `cell`.
    members: Vec<u32>,
    count: Vec<u32>,
    /// Each sphere's slot within its cell.
    slot: Vec<u32>,
}

impl Grid {
    /// A grid over the box `[origin, origin + extent]` with cells at least `min_width` wide.
    pub fn new(origin: [f64; 3], extent: [f64; 3], min_width: f64, periodic: bool, particles: usize) -> Grid {
        let mut n = [1i32; 3];
        let mut width = [0.0; 3];
        for a in 0..3 {
            n[a] = ((extent[a] / min_width).floor() as i32).max(1);
            width[a] = extent[a] / n[a] as f64;
        }
        let cells = (n[0] * n[1] * n[2]) as usize;
        // Centres at least σ apart in a w × w × w cell: at most ~√2 (w/σ + 1)³ of them
        // (the fcc packing density applied to the cell grown by σ/2 on every side).
        let ratio = width.iter().cloned().fold(0.0, f64::max) / min_width;
        let cap = ((std::f64::consts::SQRT_2 * (ratio + 1.0).powi(3)).ceil() as usize).clamp(4, particles.max(4));
        Grid {
            n,
            origin,
            width,
            periodic,
            cap,
            members: vec![NIL; cells * cap],
            count: vec![0; cells],
            slot: vec![0; particles],
        }
    }

    /// Doubles the slots per cell (only reached if overlapping spheres pile up in a cell).
    fn grow(&mut self) {
        let cap = 2 * self.cap;
        let mut members = vec![NIL; self.count.len() * cap];
        for c in 0..self.count.len() {
            let n = self.count[c] as usize;
            members[c * cap..c * cap + n].copy_from_slice(&self.members[c * self.cap..c * self.cap + n]);
        }
        self.members = members;
        self.cap = cap;
    }

    /// Lower bound of cell coordinate `c` along axis `a`: origin + c w. The upper bound of
    /// cell c is the lower bound of c + 1, computed the same way, so neighbouring cells
    /// share their face exactly.
    #[inline(always)]
    pub fn lower(&self, a: usize, c: i32) -> f64 {
        self.origin[a] + c as f64 * self.width[a]
    }

    /// Unbounded cell coordinates of a position (clamped to the grid in the chamber).
    pub fn coords_of(&self, r: [f64; 3]) -> [i32; 3] {
        let mut c = [0i32; 3];
        for a in 0..3 {
            let x = ((r[a] - self.origin[a]) / self.width[a]).floor() as i32;
            c[a] = if self.periodic { x } else { x.clamp(0, self.n[a] - 1) };
        }
        c
    }

    /// The list index of unbounded coordinates `c`, or `None` outside a bounded grid.
    #[inline(always)]
    pub fn index(&self, c: [i32; 3]) -> Option<usize> {
        let mut w = [0i32; 3];
        for a in 0..3 {
            if self.periodic {
                w[a] = c[a].rem_euclid(self.n[a]);
            } else if c[a] < 0 || c[a] >= self.n[a] {
                return None;
            } else {
                w[a] = c[a];
            }
        }
        Some(((w[2] * self.n[1] + w[1]) * self.n[0] + w[0]) as usize)
    }

    /// The 3 × 3 × 3 stencil around unbounded coordinates `c`: per axis, the list
    /// coordinates of offsets −1, 0, +1, wrapped in a periodic grid, or −1 where a bounded
    /// grid ends. Computed with compares only: no division in the hot path.
    #[inline(always)]
    pub fn stencil(&self, c: [i32; 3]) -> [[i32; 3]; 3] {
        let mut out = [[-1i32; 3]; 3];
        for a in 0..3 {
            let n = self.n[a];
            let w = if self.periodic { c[a].rem_euclid(n) } else { c[a] };
            for (o, slot) in out[a].iter_mut().enumerate() {
                let mut x = w + o as i32 - 1;
                if self.periodic {
                    if x < 0 {
                        x += n;
                    } else if x >= n {
                        x -= n;
                    }
                } else if x < 0 || x >= n {
                    x = -1;
                }
                *slot = x;
            }
        }
        out
    }

    /// The list index of in-range list coordinates.
    #[inline(always)]
    pub fn linear(&self, x: i32, y: i32, z: i32) -> usize {
        ((z * self.n[1] + y) * self.n[0] + x) as usize
    }

    /// True when a face of cell `c` along axis `a` on side `dir` (±1) is a wall of a
    /// bounded grid, which no sphere crosses.
    #[inline(always)]
    pub fn is_outer_face(&self, a: usize, c: i32, dir: i32) -> bool {
        !self.periodic && ((dir < 0 && c == 0) || (dir > 0 && c == self.n[a] - 1))
    }

    pub fn insert(&mut self, cell: usize, p: u32) {
        if self.count[cell] as usize == self.cap {
            self.grow();
        }
        let k = self.count[cell];
        self.members[cell * self.cap + k as usize] = p;
        self.slot[p as usize] = k;
        self.count[cell] = k + 1;
    }

    pub fn remove(&mut self, cell: usize, p: u32) {
        let k = self.slot[p as usize] as usize;
        let last = self.count[cell] as usize - 1;
        let moved = self.members[cell * self.cap + last];
        self.members[cell * self.cap + k] = moved;
        self.slot[moved as usize] = k as u32;
        self.members[cell * self.cap + last] = NIL;
        self.count[cell] = last as u32;
    }

    /// The spheres in a cell.
    #[inline(always)]
    pub fn members(&self, cell: usize) -> &[u32] {
        let start = cell * self.cap;
        &self.members[start..start + self.count[cell] as usize]
    }
}
