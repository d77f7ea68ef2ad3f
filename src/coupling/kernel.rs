//! The particle-grid mapping kernel [2.32]-[2.34]: a cube of half-width
//! n = kernel_radii r_p (5 r_p by default) around the particle, the
//! one-dimensional triangular weight D(x - x_i) = (n - |x - x_i|)/n^2 for
//! |x - x_i| < n evaluated at the cell centres, product over the three axes,
//! weights normalised to sum to one. Cells beyond a wall are folded back
//! (mirrored about the wall) into the domain; periodic axes wrap; weight on
//! blocked cells (internal solids, outside a column) is dropped and the rest
//! renormalised. The same weights map particle volume, drag coefficients and
//! momentum to the grid and interpolate gas quantities back, so volume and
//! momentum are conserved exactly.

use crate::config::gas::GasCase;
use crate::config::{diameter_bounds, domain_bounds, Case};
use crate::error::InputError;
use crate::gas::grid::Grid;
use std::path::Path;

/// Most cells one axis of the kernel may touch (checked by [`check_footprint`]).
pub const MAX_1D: usize = 10;

/// The mapping cube of the largest particle must fit in [`MAX_1D`] cells
/// per axis of the `[gas]` grid.
pub fn check_footprint(path: &Path, case: &Case, g: &GasCase) -> Result<(), InputError> {
    let (lo, hi) = domain_bounds(&case.domain);
    let d_max = case.species.iter().map(|s| diameter_bounds(s).1).fold(0.0, f64::max);
    let half = g.kernel_radii * d_max / 2.0;
    for k in 0..3 {
        let h = (hi[k] - lo[k]) / g.cells[k] as f64;
        if 2.0 * half / h + 2.0 > MAX_1D as f64 {
            return Err(InputError::new(
                path,
                format!("gas.cells[{k}]"),
                format!(
                    "cell size {h:.3e} m is too small for the mapping cube of half-width {half:.3e} m (kernel_radii x r_p): at most {} cells per axis; use coarser cells",
                    MAX_1D - 2
                ),
            ));
        }
    }
    Ok(())
}

/// One axis' weights: cell indices along the axis and their weights (sum 1).
#[derive(Clone, Copy)]
pub struct Axis {
    pub idx: [u32; MAX_1D],
    pub w: [f64; MAX_1D],
    pub len: usize,
    /// Smallest and largest of `idx[..len]`.
    pub min: u32,
    pub max: u32,
}

impl Axis {
    pub const EMPTY: Axis = Axis { idx: [0; MAX_1D], w: [0.0; MAX_1D], len: 0, min: 0, max: 0 };
}

/// Weights along one axis for a particle at `x` with kernel half-width `half`.
pub fn axis_weights(x: f64, half: f64, lo: f64, h: f64, n: usize, periodic: bool) -> Axis {
    let mut a = Axis::EMPTY;
    fill_axis(&mut a, x, half, lo, h, n, periodic);
    a
}

/// [`axis_weights`] into an existing slot.
#[inline]
///
/// The weight of cell k is (n - |x_k - x|)/n^2 normalised over the axis;
/// the n^2 cancels in the normalisation, so the raw weights
/// n - |x_k - x| are normalised with one reciprocal per axis instead of two
/// divisions per cell (the same weights up to rounding).
pub fn fill_axis(a: &mut Axis, x: f64, half: f64, lo: f64, h: f64, n: usize, periodic: bool) {
    a.len = 0;
    let s = (x - lo) / h - 0.5; // position in cell-centre units
    let hr = half / h;
    let k0 = (s - hr).ceil() as i64;
    let k1 = (s + hr).floor() as i64;
    let mut sum = 0.0;
    let ni = n as i64;
    for k in k0..=k1 {
        let xc = lo + (k as f64 + 0.5) * h;
        let dist = (xc - x).abs();
        if dist >= half || a.len == MAX_1D {
            continue;
        }
        let w = half - dist;
        let kk = if periodic {
            k.rem_euclid(ni)
        } else {
            // Fold back (mirror about the wall faces), repeatedly for wide kernels.
            let mut q = k;
            loop {
                if q < 0 {
                    q = -1 - q;
                } else if q >= ni {
                    q = 2 * ni - 1 - q;
                } else {
                    break;
                }
            }
            q
        };
        a.idx[a.len] = kk as u32;
        a.w[a.len] = w;
        if a.len == 0 {
            (a.min, a.max) = (kk as u32, kk as u32);
        } else {
            a.min = a.min.min(kk as u32);
            a.max = a.max.max(kk as u32);
        }
        a.len += 1;
        sum += w;
    }
    if sum > 0.0 {
        let inv = 1.0 / sum;
        for w in a.w[..a.len].iter_mut() {
            *w *= inv;
        }
    } else {
        // Kernel narrower than half a cell and between centres: nearest cell.
        let k = (((x - lo) / h).floor().max(0.0) as usize).min(n - 1);
        a.idx[0] = k as u32;
        a.w[0] = 1.0;
        a.len = 1;
        (a.min, a.max) = (k as u32, k as u32);
    }
}

/// The kernel of one particle: per-axis weights, the renormalisation for
/// blocked cells, or a single cell when the cube lies entirely over solids.
#[derive(Clone, Copy)]
pub struct ParticleKernel {
    pub ax: [Axis; 3],
    pub norm: f64,
    /// u32::MAX, or the one cell that takes all the weight.
    pub single: u32,
}

impl ParticleKernel {
    pub const EMPTY: ParticleKernel = ParticleKernel { ax: [Axis::EMPTY; 3], norm: 1.0, single: u32::MAX };

    /// Build the kernel of a particle at `x` with radius `r`.
    pub fn fill(&mut self, g: &Grid, kernel_radii: f64, x: &[f64; 3], r: f64) {
        let half = kernel_radii * r;
        for d in 0..3 {
            fill_axis(&mut self.ax[d], x[d], half, g.lo[d], g.h[d], g.n[d], g.periodic[d]);
        }
        self.norm = 1.0;
        self.single = u32::MAX;
        if g.any_blocked {
            let (nx, ny) = (g.n[0], g.n[1]);
            let ax = &self.ax;
            let mut total = 0.0;
            let mut any = false;
            for kz in 0..ax[2].len {
                for ky in 0..ax[1].len {
                    for kx in 0..ax[0].len {
                        let c = (ax[2].idx[kz] as usize * ny + ax[1].idx[ky] as usize) * nx + ax[0].idx[kx] as usize;
                        if g.blocked[c] {
                            any = true;
                        } else {
                            total += ax[2].w[kz] * ax[1].w[ky] * ax[0].w[kx];
                        }
                    }
                }
            }
            if any {
                if total <= 0.0 {
                    // Entirely over solid cells: its own cell takes everything.
                    self.single = g.locate(x) as u32;
                } else {
                    self.norm = 1.0 / total;
                }
            }
        }
    }

    /// Half-open range of cell indices `[lo, hi)` that [`Self::for_each`]
    /// may visit (empty kernel: `(usize::MAX, 0)`).
    #[inline]
    pub fn cell_range(&self, g: &Grid) -> (usize, usize) {
        if self.single != u32::MAX {
            return (self.single as usize, self.single as usize + 1);
        }
        let ax = &self.ax;
        if ax.iter().any(|a| a.len == 0) {
            return (usize::MAX, 0);
        }
        let (x0, x1) = (ax[0].min as usize, ax[0].max as usize);
        let (y0, y1) = (ax[1].min as usize, ax[1].max as usize);
        let (z0, z1) = (ax[2].min as usize, ax[2].max as usize);
        let (nx, ny) = (g.n[0], g.n[1]);
        ((z0 * ny + y0) * nx + x0, (z1 * ny + y1) * nx + x1 + 1)
    }

    /// Call `f(cell, weight)` for every fluid cell the kernel touches; the
    /// weights sum to one.
    #[inline]
    pub fn for_each(&self, g: &Grid, mut f: impl FnMut(usize, f64)) {
        if self.single != u32::MAX {
            f(self.single as usize, 1.0);
            return;
        }
        let (nx, ny) = (g.n[0], g.n[1]);
        let ax = &self.ax;
        for kz in 0..ax[2].len {
            for ky in 0..ax[1].len {
                let wzy = ax[2].w[kz] * ax[1].w[ky] * self.norm;
                let base = (ax[2].idx[kz] as usize * ny + ax[1].idx[ky] as usize) * nx;
                for kx in 0..ax[0].len {
                    let c = base + ax[0].idx[kx] as usize;
                    if !g.any_blocked || !g.blocked[c] {
                        f(c, wzy * ax[0].w[kx]);
                    }
                }
            }
        }
    }
}

/// Call `f(cell, weight)` for every cell the kernel of a particle at `x`
/// with radius `r` touches; the weights sum to one.
pub fn for_each_weight(g: &Grid, kernel_radii: f64, x: &[f64; 3], r: f64, f: impl FnMut(usize, f64)) {
    let mut k = ParticleKernel::EMPTY;
    k.fill(g, kernel_radii, x, r);
    k.for_each(g, f);
}
