//! Conforming triangular mesh of the sensor cross-section (docs/ect.md,
//! "Sensor and field model"): concentric node rings on every material
//! interface (r = R, wall outer radius, screen) and on the electrode ring,
//! with a node exactly on every electrode edge and graded refinement around
//! the edges (the field singularity): element size h_edge + grade x distance
//! to the nearest edge, capped at h (m). One half-sector
//! (0 <= theta <= pi/N) is triangulated and replicated by the 2N
//! mirror/rotation copies, so the mesh has the sensor's full dihedral
//! symmetry: symmetric electrode pairs see congruent meshes.

use super::sensor::{Gaps, Sensor};

/// Material of a triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// Imaging region r < R (variable permittivity).
    Interior,
    /// Column wall.
    Wall,
    /// Air between wall and screen.
    Air,
}

/// What a node is held at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    Free,
    /// On electrode k (0-based).
    Electrode(usize),
    /// Earthed: screen or grounded gap.
    Ground,
}

pub struct Mesh {
    /// Node coordinates, m, origin on the column axis.
    pub nodes: Vec<[f64; 2]>,
    pub tris: Vec<[usize; 3]>,
    pub region: Vec<Region>,
    pub kind: Vec<NodeKind>,
    pub n_electrodes: usize,
    /// Element size in the imaging region, m.
    pub h: f64,
}

/// Positions of `n+1` points on [a, b] distributed with density 1/spacing(x).
fn graded(a: f64, b: f64, spacing: &dyn Fn(f64) -> f64, min_segments: usize) -> Vec<f64> {
    const M: usize = 2000;
    let dx = (b - a) / M as f64;
    let mut cum = vec![0.0; M + 1];
    for k in 0..M {
        let xm = a + (k as f64 + 0.5) * dx;
        cum[k + 1] = cum[k] + dx / spacing(xm).max(1e-12);
    }
    let total = cum[M];
    let n = (total.ceil() as usize).max(min_segments).max(1);
    let mut out = Vec::with_capacity(n + 1);
    out.push(a);
    let mut k = 0usize;
    for s in 1..n {
        let target = total * s as f64 / n as f64;
        while k < M && cum[k + 1] < target {
            k += 1;
        }
        let f = if cum[k + 1] > cum[k] { (target - cum[k]) / (cum[k + 1] - cum[k]) } else { 0.0 };
        out.push(a + (k as f64 + f) * dx);
    }
    out.push(b);
    out
}

struct Ring {
    r: f64,
    /// Local angles 0 = t_0 < ... < t_n = pi/N.
    t: Vec<f64>,
    offset: usize,
}

impl Ring {
    fn n(&self) -> usize {
        self.t.len() - 1
    }
}

/// Build the mesh for a sensor with imaging-region element size `h` (m).
pub fn build(sensor: &Sensor, h: f64) -> Mesh {
    build_with_rings(sensor, h, &[])
}

/// As [`build`], with extra node rings at the given radii (m) inside the
/// column, e.g. to make a concentric object's boundary conforming.
pub fn build_with_rings(sensor: &Sensor, h: f64, extra: &[f64]) -> Mesh {
    let ne = sensor.electrodes;
    let theta = std::f64::consts::PI / ne as f64; // half pitch
    let beta = 0.5 * sensor.electrode_arc_deg.to_radians(); // half arc
    let re = sensor.electrode_radius();
    let he = h / sensor.mesh_edge_refine;
    let g = sensor.mesh_grade;
    // Edge points of the half-sector (edge of electrode 1 and of electrode 2).
    let edges = [(re * beta.cos(), re * beta.sin()), (re * (2.0 * theta - beta).cos(), re * (2.0 * theta - beta).sin())];
    let size_at = |x: f64, y: f64| -> f64 {
        let d = edges.iter().map(|(ex, ey)| ((x - ex).powi(2) + (y - ey).powi(2)).sqrt()).fold(f64::INFINITY, f64::min);
        (he + g * d).min(h)
    };
    // Ring radii: every interface is a ring.
    let mut fixed = vec![sensor.inner_radius_m, sensor.wall_outer_radius_m, re, sensor.screen_radius_m];
    fixed.extend(extra.iter().cloned().filter(|r| *r > 0.0 && *r < sensor.screen_radius_m));
    fixed.sort_by(|a, b| a.partial_cmp(b).unwrap());
    fixed.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let hr = |r: f64| (he + g * (r - re).abs()).min(h);
    let mut radii: Vec<f64> = Vec::new();
    let mut lo = 0.0;
    for &hi in &fixed {
        let pts = graded(lo, hi, &hr, 1);
        radii.extend_from_slice(&pts[1..]);
        lo = hi;
    }
    // Angles per ring.
    let mut rings: Vec<Ring> = Vec::new();
    let mut offset = 1usize; // node 0 is the centre
    for &r in &radii {
        let split = r >= 0.5 * re;
        let spacing = |t: f64| size_at(r * t.cos(), r * t.sin()) / r;
        let mut t = if split {
            let mut a = graded(0.0, beta, &spacing, 1);
            let b = graded(beta, theta, &spacing, 1);
            a.extend_from_slice(&b[1..]);
            a
        } else {
            graded(0.0, theta, &spacing, 1)
        };
        // Exact end points (no drift).
        *t.last_mut().unwrap() = theta;
        let ring = Ring { r, t, offset };
        offset += 2 * ne * ring.n();
        rings.push(ring);
    }
    let n_nodes = offset;
    // Node coordinates and kinds.
    let mut nodes = vec![[0.0, 0.0]; n_nodes];
    let mut kind = vec![NodeKind::Free; n_nodes];
    let tol = 1e-12;
    for ring in &rings {
        let n = ring.n();
        let full = 2 * n * ne;
        let is_el = (ring.r - re).abs() < 1e-12;
        let is_screen = (ring.r - sensor.screen_radius_m).abs() < 1e-12;
        for p in 0..full {
            let s = p / (2 * n);
            let q = p % (2 * n);
            let (ang, near_center, dist) = if q <= n {
                (s as f64 * 2.0 * theta + ring.t[q], s, ring.t[q])
            } else {
                ((s + 1) as f64 * 2.0 * theta - ring.t[2 * n - q], (s + 1) % ne, ring.t[2 * n - q])
            };
            nodes[ring.offset + p] = [ring.r * ang.cos(), ring.r * ang.sin()];
            if is_screen {
                kind[ring.offset + p] = NodeKind::Ground;
            } else if is_el {
                if dist <= beta + tol {
                    kind[ring.offset + p] = NodeKind::Electrode(near_center);
                } else if sensor.gaps == Gaps::Grounded {
                    kind[ring.offset + p] = NodeKind::Ground;
                }
            }
        }
    }
    // Local triangulation of the half-sector: (ring index or usize::MAX for the centre, local index).
    type L = (usize, usize);
    let center: L = (usize::MAX, 0);
    let mut local: Vec<[L; 3]> = Vec::new();
    let lpos = |l: L| -> (f64, f64) {
        if l.0 == usize::MAX {
            (0.0, 0.0)
        } else {
            let rg = &rings[l.0];
            (rg.r * rg.t[l.1].cos(), rg.r * rg.t[l.1].sin())
        }
    };
    let d2 = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
    for j in 0..rings[0].n() {
        local.push([center, (0, j), (0, j + 1)]);
    }
    for k in 0..rings.len() - 1 {
        let (na, nb) = (rings[k].n(), rings[k + 1].n());
        let (mut i, mut j) = (0usize, 0usize);
        while i < na || j < nb {
            let adv_a = if i == na {
                false
            } else if j == nb {
                true
            } else {
                d2(lpos((k, i + 1)), lpos((k + 1, j))) <= d2(lpos((k + 1, j + 1)), lpos((k, i)))
            };
            if adv_a {
                local.push([(k, i), (k + 1, j), (k, i + 1)]);
                i += 1;
            } else {
                local.push([(k, i), (k + 1, j), (k + 1, j + 1)]);
                j += 1;
            }
        }
    }
    let glob = |l: L, s: usize, m: bool| -> usize {
        if l.0 == usize::MAX {
            return 0;
        }
        let rg = &rings[l.0];
        let n = rg.n() as i64;
        let full = 2 * n * ne as i64;
        let p = 2 * n * s as i64 + if m { -(l.1 as i64) } else { l.1 as i64 };
        rg.offset + p.rem_euclid(full) as usize
    };
    let mut tris = Vec::with_capacity(local.len() * 2 * ne);
    let mut region = Vec::with_capacity(local.len() * 2 * ne);
    for s in 0..ne {
        for m in [false, true] {
            for t in &local {
                let g3 = [glob(t[0], s, m), glob(t[1], s, m), glob(t[2], s, m)];
                let c = [0, 1, 2].iter().fold((0.0, 0.0), |acc, &q| {
                    let p = lpos(t[q]);
                    (acc.0 + p.0 / 3.0, acc.1 + p.1 / 3.0)
                });
                let rc = (c.0 * c.0 + c.1 * c.1).sqrt();
                let reg = if rc < sensor.inner_radius_m {
                    Region::Interior
                } else if rc < sensor.wall_outer_radius_m {
                    Region::Wall
                } else {
                    Region::Air
                };
                tris.push(g3);
                region.push(reg);
            }
        }
    }
    Mesh { nodes, tris, region, kind, n_electrodes: ne, h }
}

impl Mesh {
    /// Twice the signed area of triangle e.
    pub fn area(&self, e: usize) -> f64 {
        let [a, b, c] = self.tris[e];
        let (pa, pb, pc) = (self.nodes[a], self.nodes[b], self.nodes[c]);
        0.5 * ((pb[0] - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (pb[1] - pa[1])).abs()
    }
    pub fn centroid(&self, e: usize) -> [f64; 2] {
        let [a, b, c] = self.tris[e];
        [(self.nodes[a][0] + self.nodes[b][0] + self.nodes[c][0]) / 3.0, (self.nodes[a][1] + self.nodes[b][1] + self.nodes[c][1]) / 3.0]
    }
    /// Points inside triangle e (a regular barycentric sub-grid of k^2 points,
    /// each standing for an equal share of the area).
    pub fn subpoints(&self, e: usize, k: usize) -> Vec<[f64; 2]> {
        let [a, b, c] = self.tris[e];
        let (pa, pb, pc) = (self.nodes[a], self.nodes[b], self.nodes[c]);
        let mut out = Vec::with_capacity(k * k);
        // k^2 congruent sub-triangles; take their centroids.
        let kf = k as f64;
        for i in 0..k {
            for j in 0..k - i {
                // upward sub-triangle
                let (u, v) = ((i as f64 + 1.0 / 3.0) / kf, (j as f64 + 1.0 / 3.0) / kf);
                out.push(bary(pa, pb, pc, u, v));
                if i + j + 1 < k {
                    let (u, v) = ((i as f64 + 2.0 / 3.0) / kf, (j as f64 + 2.0 / 3.0) / kf);
                    out.push(bary(pa, pb, pc, u, v));
                }
            }
        }
        out
    }
    pub fn interior_elements(&self) -> Vec<usize> {
        (0..self.tris.len()).filter(|&e| self.region[e] == Region::Interior).collect()
    }
}

fn bary(pa: [f64; 2], pb: [f64; 2], pc: [f64; 2], u: f64, v: f64) -> [f64; 2] {
    [pa[0] + u * (pb[0] - pa[0]) + v * (pc[0] - pa[0]), pa[1] + u * (pb[1] - pa[1]) + v * (pc[1] - pa[1])]
}
