//! The staggered (MAC) grid: pressure, density and eps_f at cell centres,
//! velocity component d on the faces normal to axis d (`docs/model.md`, Gas phase).
//!
//! Cell index `c = (k ny + j) nx + i`. Faces of component d have the cell
//! counts with one more along d: `(k m1 + j) m0 + i` with `m = n`, `m[d] += 1`;
//! face `i` along d lies between cells `i - 1` and `i`.

use crate::config::case::{Case, Domain};
use crate::config::domain_bounds;
use crate::config::gas::{GasCase, WallSlip};

/// What a face is, for the momentum and pressure equations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaceKind {
    /// Between two fluid cells (lo along -d, hi along +d); solved.
    Interior { lo: u32, hi: u32 },
    /// Velocity prescribed: wall (0), inlet (superficial velocity) or a face
    /// of a blocked cell.
    Fixed,
    /// Pressure outlet on top: one fluid cell below; solved with p = 0 (gauge)
    /// half a cell above the cell centre.
    Outlet { lo: u32 },
    /// The +d end of a periodic axis: the same face as the given one.
    Alias(u32),
}

/// Neighbour code of a face along one axis: >= 0 a face index, or a ghost.
pub const GHOST_ANTI: i32 = -1; // no-slip wall: ghost value -u
pub const GHOST_SYM: i32 = -2; // free slip / zero gradient: ghost value +u

#[derive(Debug, Clone)]
pub struct Grid {
    pub n: [usize; 3],
    pub h: [f64; 3],
    pub lo: [f64; 3],
    pub periodic: [bool; 3],
    /// Cells inside internal solids or outside a cylindrical column.
    pub blocked: Vec<bool>,
    /// Whether any cell is blocked.
    pub any_blocked: bool,
    /// Per component: kind of each face.
    pub kind: [Vec<FaceKind>; 3],
    /// Per component: prescribed superficial velocity of fixed faces, m/s.
    pub inflow: [Vec<f64>; 3],
    /// Per component, per face: neighbour faces of the same component along
    /// -x, +x, -y, +y, -z, +z (codes above).
    pub nb: [Vec<[i32; 6]>; 3],
    /// Per cell: the six faces (component, index) -x, +x, -y, +y, -z, +z,
    /// aliases resolved.
    pub cell_faces: Vec<[u32; 6]>,
}

impl Grid {
    pub fn ncell(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }
    #[inline]
    pub fn cell(&self, i: usize, j: usize, k: usize) -> usize {
        (k * self.n[1] + j) * self.n[0] + i
    }
    #[inline]
    pub fn ijk(&self, c: usize) -> [usize; 3] {
        let i = c % self.n[0];
        let r = c / self.n[0];
        [i, r % self.n[1], r / self.n[1]]
    }
    /// Face counts of component d.
    pub fn fdim(&self, d: usize) -> [usize; 3] {
        let mut m = self.n;
        m[d] += 1;
        m
    }
    #[inline]
    pub fn face(&self, d: usize, i: usize, j: usize, k: usize) -> usize {
        let m = self.fdim(d);
        (k * m[1] + j) * m[0] + i
    }
    pub fn face_ijk(&self, d: usize, f: usize) -> [usize; 3] {
        let m = self.fdim(d);
        let i = f % m[0];
        let r = f / m[0];
        [i, r % m[1], r / m[1]]
    }
    pub fn nface(&self, d: usize) -> usize {
        let m = self.fdim(d);
        m[0] * m[1] * m[2]
    }
    pub fn cell_volume(&self) -> f64 {
        self.h[0] * self.h[1] * self.h[2]
    }
    /// Area of a face normal to d, m^2.
    pub fn area(&self, d: usize) -> f64 {
        match d {
            0 => self.h[1] * self.h[2],
            1 => self.h[0] * self.h[2],
            _ => self.h[0] * self.h[1],
        }
    }
    pub fn centre(&self, c: usize) -> [f64; 3] {
        let ijk = self.ijk(c);
        [0, 1, 2].map(|d| self.lo[d] + (ijk[d] as f64 + 0.5) * self.h[d])
    }
    /// Cell containing a point (clamped to the grid).
    pub fn locate(&self, x: &[f64; 3]) -> usize {
        let ijk = [0, 1, 2].map(|d| (((x[d] - self.lo[d]) / self.h[d]).floor().max(0.0) as usize).min(self.n[d] - 1));
        self.cell(ijk[0], ijk[1], ijk[2])
    }

    /// Build the grid of a case's `[gas]` section.
    pub fn from_case(case: &Case, g: &GasCase) -> Grid {
        let (lo, hi) = domain_bounds(&case.domain);
        let n = g.cells;
        let h = [0, 1, 2].map(|d| (hi[d] - lo[d]) / n[d] as f64);
        let mut periodic = [false; 3];
        if let Domain::Box { walls, .. } = &case.domain {
            periodic[0] = !walls.iter().any(|w| w == "x-");
            periodic[1] = !walls.iter().any(|w| w == "y-");
        }
        let mut grid = Grid {
            n,
            h,
            lo,
            periodic,
            blocked: vec![false; n[0] * n[1] * n[2]],
            any_blocked: false,
            kind: Default::default(),
            inflow: Default::default(),
            nb: Default::default(),
            cell_faces: Vec::new(),
        };
        let solids = match &case.domain {
            Domain::Box { solids, .. } | Domain::Cylinder { solids, .. } => solids.clone(),
        };
        for c in 0..grid.ncell() {
            let x = grid.centre(c);
            let in_solid = solids.iter().any(|s| (0..3).all(|d| x[d] > s.min_m[d] && x[d] < s.max_m[d]));
            let outside = match &case.domain {
                Domain::Cylinder { diameter_m, .. } => {
                    let r = diameter_m / 2.0;
                    (x[0] - r).powi(2) + (x[1] - r).powi(2) > r * r
                }
                _ => false,
            };
            grid.blocked[c] = in_solid || outside;
        }
        grid.any_blocked = grid.blocked.iter().any(|&b| b);
        grid.build_faces(g, g.wall);
        grid
    }

    /// Face kinds, inflow velocities, neighbour tables and cell faces.
    pub fn build_faces(&mut self, g: &GasCase, slip: WallSlip) {
        self.any_blocked = self.blocked.iter().any(|&b| b);
        let n = self.n;
        for d in 0..3 {
            let nf = self.nface(d);
            let mut kind = vec![FaceKind::Fixed; nf];
            let mut inflow = vec![0.0; nf];
            for (f, kf) in kind.iter_mut().enumerate() {
                let ijk = self.face_ijk(d, f);
                let a = ijk[d];
                let cell_at = |ad: usize| {
                    let mut q = ijk;
                    q[d] = ad;
                    self.cell(q[0], q[1], q[2])
                };
                if a > 0 && a < n[d] {
                    let (l, r) = (cell_at(a - 1), cell_at(a));
                    if !self.blocked[l] && !self.blocked[r] {
                        *kf = FaceKind::Interior { lo: l as u32, hi: r as u32 };
                    }
                } else if self.periodic[d] {
                    if a == 0 {
                        let (l, r) = (cell_at(n[d] - 1), cell_at(0));
                        if !self.blocked[l] && !self.blocked[r] {
                            *kf = FaceKind::Interior { lo: l as u32, hi: r as u32 };
                        }
                    } else {
                        let mut q = ijk;
                        q[d] = 0;
                        *kf = FaceKind::Alias(self.face(d, q[0], q[1], q[2]) as u32);
                    }
                } else if d == 2 && a == n[2] {
                    let l = cell_at(n[2] - 1);
                    if !self.blocked[l] {
                        *kf = FaceKind::Outlet { lo: l as u32 };
                    }
                } else if d == 2 && a == 0 {
                    let r = cell_at(0);
                    if !self.blocked[r] {
                        let x = self.lo[0] + (ijk[0] as f64 + 0.5) * self.h[0];
                        let y = self.lo[1] + (ijk[1] as f64 + 0.5) * self.h[1];
                        inflow[f] = g
                            .inlet
                            .iter()
                            .find(|s| x >= s.min_m[0] && x < s.max_m[0] && y >= s.min_m[1] && y < s.max_m[1])
                            .map(|s| s.velocity_m_s)
                            .unwrap_or(g.background_velocity_m_s);
                    }
                }
            }
            // Neighbour tables.
            let m = self.fdim(d);
            let wall_code = if slip == WallSlip::NoSlip { GHOST_ANTI } else { GHOST_SYM };
            let mut nb = vec![[GHOST_SYM; 6]; nf];
            for (f, row) in nb.iter_mut().enumerate() {
                let ijk = self.face_ijk(d, f);
                for e in 0..3 {
                    for (s, step) in [(-1i64), 1].into_iter().enumerate() {
                        let a = ijk[e] as i64 + step;
                        let code = if a >= 0 && (a as usize) < m[e] {
                            let mut q = ijk;
                            q[e] = a as usize;
                            self.face(d, q[0], q[1], q[2]) as i32
                        } else if self.periodic[e] {
                            // Wrap: along d the periodic faces are 0..n-1.
                            let period = n[e] as i64;
                            let w = a.rem_euclid(period) as usize;
                            let mut q = ijk;
                            q[e] = w;
                            self.face(d, q[0], q[1], q[2]) as i32
                        } else if e == d || (e == 2 && step > 0) {
                            GHOST_SYM // along its own axis, or the outlet: zero gradient
                        } else {
                            wall_code
                        };
                        row[2 * e + s] = code;
                    }
                }
            }
            self.kind[d] = kind;
            self.inflow[d] = inflow;
            self.nb[d] = nb;
        }
        // Resolve aliases in the neighbour tables.
        for d in 0..3 {
            let kinds = self.kind[d].clone();
            for row in self.nb[d].iter_mut() {
                for v in row.iter_mut() {
                    if *v >= 0 {
                        if let FaceKind::Alias(t) = kinds[*v as usize] {
                            *v = t as i32;
                        }
                    }
                }
            }
        }
        let mut cf = Vec::with_capacity(self.ncell());
        for c in 0..self.ncell() {
            let [i, j, k] = self.ijk(c);
            let mut row = [0u32; 6];
            for d in 0..3 {
                let mut q = [i, j, k];
                let f0 = self.face(d, q[0], q[1], q[2]);
                q[d] += 1;
                let mut f1 = self.face(d, q[0], q[1], q[2]);
                if let FaceKind::Alias(t) = self.kind[d][f1] {
                    f1 = t as usize;
                }
                row[2 * d] = f0 as u32;
                row[2 * d + 1] = f1 as u32;
            }
            cf.push(row);
        }
        self.cell_faces = cf;
    }

    /// Open bottom area of each inflow (sum over bottom faces of A u_sup), m^3/s.
    pub fn inflow_volume_rate(&self) -> f64 {
        self.inflow[2].iter().sum::<f64>() * self.area(2)
    }

    /// Open bottom area (faces under fluid cells), m^2.
    pub fn bottom_area(&self) -> f64 {
        (0..self.n[0] * self.n[1]).filter(|&c| !self.blocked[c]).count() as f64 * self.area(2)
    }
}
