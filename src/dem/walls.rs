//! Wall geometry for particle-wall contacts: planes (box faces, bottom plate,
//! lid), the inner surface of a vertical cylinder, and axis-aligned internal
//! solid boxes. Walls are static and of infinite mass (m_ab = m_a).

use crate::config::case::{Domain, SolidBox};
use crate::dem::contact::V3;

/// One wall object. Each particle keeps one contact history slot per wall.
#[derive(Debug, Clone)]
pub enum Wall {
    /// Half-space boundary: particles live where (x - point) . normal > 0;
    /// `normal` is the unit normal pointing into the domain.
    Plane { point: V3, normal: V3 },
    /// Vertical cylinder, axis through (cx, cy) along z; particles inside.
    Cylinder { cx: f64, cy: f64, radius: f64 },
    /// Solid axis-aligned box; particles outside.
    Solid { min: V3, max: V3 },
}

/// Contact of a particle with a wall: unit normal from the particle centre
/// towards the wall (n_ab with b the wall), and distance centre-to-surface.
#[derive(Debug, Clone, Copy)]
pub struct WallGap {
    pub normal: V3,
    pub distance: f64,
}

impl Wall {
    /// Gap between a particle at `x` and this wall; None when the wall is
    /// further away than `reach` (cheap rejection).
    #[inline]
    pub fn gap(&self, x: &V3, reach: f64) -> Option<WallGap> {
        match self {
            Wall::Plane { point, normal } => {
                let d = (x - point).dot(normal);
                (d < reach).then(|| WallGap { normal: -normal, distance: d })
            }
            Wall::Cylinder { cx, cy, radius } => {
                let dx = x.x - cx;
                let dy = x.y - cy;
                let rho = (dx * dx + dy * dy).sqrt();
                let d = radius - rho;
                if d >= reach {
                    return None;
                }
                let normal = if rho > 0.0 { V3::new(dx / rho, dy / rho, 0.0) } else { V3::new(1.0, 0.0, 0.0) };
                Some(WallGap { normal, distance: d })
            }
            Wall::Solid { min, max } => {
                // Closest point on the box to x.
                let c = V3::new(x.x.clamp(min.x, max.x), x.y.clamp(min.y, max.y), x.z.clamp(min.z, max.z));
                let v = c - x;
                let d2 = v.norm_squared();
                if d2 >= reach * reach {
                    return None;
                }
                if d2 == 0.0 {
                    // Centre inside the solid: push out through the nearest face.
                    let cand = [
                        (x.x - min.x, V3::new(1.0, 0.0, 0.0)),
                        (max.x - x.x, V3::new(-1.0, 0.0, 0.0)),
                        (x.y - min.y, V3::new(0.0, 1.0, 0.0)),
                        (max.y - x.y, V3::new(0.0, -1.0, 0.0)),
                        (x.z - min.z, V3::new(0.0, 0.0, 1.0)),
                        (max.z - x.z, V3::new(0.0, 0.0, -1.0)),
                    ];
                    let (depth, n) = cand.iter().fold((f64::INFINITY, V3::zeros()), |a, b| if b.0 < a.0 { *b } else { a });
                    return Some(WallGap { normal: n, distance: -depth });
                }
                let d = d2.sqrt();
                Some(WallGap { normal: v / d, distance: d })
            }
        }
    }

    /// Whether a sphere of radius r at x is fully on the fluid side.
    pub fn admits(&self, x: &V3, r: f64) -> bool {
        match self.gap(x, r) {
            None => true,
            Some(g) => g.distance >= r,
        }
    }
}

/// All walls of a domain, in a fixed order.
pub fn walls_of(domain: &Domain) -> Vec<Wall> {
    let mut walls = Vec::new();
    let plane = |p: [f64; 3], n: [f64; 3]| Wall::Plane { point: V3::from(p), normal: V3::from(n) };
    let add_solids = |walls: &mut Vec<Wall>, solids: &[SolidBox]| {
        for s in solids {
            walls.push(Wall::Solid { min: V3::from(s.min_m), max: V3::from(s.max_m) });
        }
    };
    match domain {
        Domain::Box { size_m, walls: faces, solids } => {
            let [lx, ly, lz] = *size_m;
            for f in faces {
                walls.push(match f.as_str() {
                    "x-" => plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
                    "x+" => plane([lx, 0.0, 0.0], [-1.0, 0.0, 0.0]),
                    "y-" => plane([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
                    "y+" => plane([0.0, ly, 0.0], [0.0, -1.0, 0.0]),
                    "z-" => plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
                    _ => plane([0.0, 0.0, lz], [0.0, 0.0, -1.0]),
                });
            }
            add_solids(&mut walls, solids);
        }
        Domain::Cylinder { diameter_m, height_m, bottom_wall, top_wall, solids } => {
            let r = diameter_m / 2.0;
            walls.push(Wall::Cylinder { cx: r, cy: r, radius: r });
            if *bottom_wall {
                walls.push(plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]));
            }
            if *top_wall {
                walls.push(plane([0.0, 0.0, *height_m], [0.0, 0.0, -1.0]));
            }
            add_solids(&mut walls, solids);
        }
    }
    walls
}

/// Whether a point lies inside the vessel (ignoring internal solids).
pub fn inside_vessel(domain: &Domain, x: &V3) -> bool {
    match domain {
        Domain::Box { size_m, .. } => (0..3).all(|k| x[k] >= 0.0 && x[k] <= size_m[k]),
        Domain::Cylinder { diameter_m, height_m, .. } => {
            let r = diameter_m / 2.0;
            let dx = x.x - r;
            let dy = x.y - r;
            dx * dx + dy * dy <= r * r && x.z >= 0.0 && x.z <= *height_m
        }
    }
}
