//! Test objects (docs/ect.md, "Validation"): phantoms made of discs,
//! annuli and half-planes at the high permittivity in the low one, their
//! forward capacitances through the nonlinear field model, their true
//! images (covered fraction per pixel), and `spoutlab ect phantoms`, which
//! writes them as CAPS.csv and OUT.truth.csv.

use super::caps;
use super::fem::{pair_vector, Fem};
use super::pixels::PixelGrid;
use super::sensor::Sensor;
use anyhow::Result;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// A test object: the region where the permittivity is high.
#[derive(Debug, Clone)]
pub enum Shape {
    /// Disc centred at (x, y) with radius r (m).
    Disc { x: f64, y: f64, r: f64 },
    /// r0 <= r < r1 around the axis.
    Annulus { r0: f64, r1: f64 },
    /// y < y0.
    Below { y0: f64 },
}

/// A named test object made of shapes.
#[derive(Debug, Clone)]
pub struct Phantom {
    pub name: String,
    pub shapes: Vec<Shape>,
}

impl Phantom {
    /// Whether (x, y) (m, origin on the axis) is inside the object.
    pub fn inside(&self, x: f64, y: f64) -> bool {
        self.shapes.iter().any(|s| match *s {
            Shape::Disc { x: cx, y: cy, r } => (x - cx).powi(2) + (y - cy).powi(2) < r * r,
            Shape::Annulus { r0, r1 } => {
                let rr = (x * x + y * y).sqrt();
                rr >= r0 && rr < r1
            }
            Shape::Below { y0 } => y < y0,
        })
    }
    /// Covered fraction of each interior element (16 sub-points).
    pub fn element_fraction(&self, fem: &Fem) -> Vec<f64> {
        fem.interior
            .iter()
            .map(|&e| {
                let pts = fem.mesh.subpoints(e, 4);
                pts.iter().filter(|p| self.inside(p[0], p[1])).count() as f64 / pts.len() as f64
            })
            .collect()
    }
    /// True pixel image: covered fraction of the in-circle part of each pixel.
    pub fn pixel_image(&self, grid: &PixelGrid) -> Vec<f64> {
        grid.average(20, |x, y| if self.inside(x, y) { 1.0 } else { 0.0 })
    }
}

/// The five standard phantoms (R = inner radius): centred disc 0.3R,
/// off-centre disc 0.3R at (0.5R, 0), annulus 0.7R-R, lower half, two discs
/// 0.2R at (0, +-0.5R); the objects of the reference comparison (docs/ect.md,
/// "Validation").
pub fn standard_phantoms(r: f64) -> Vec<Phantom> {
    vec![
        Phantom { name: "centre_disc_r0.3R".into(), shapes: vec![Shape::Disc { x: 0.0, y: 0.0, r: 0.3 * r }] },
        Phantom { name: "offcentre_disc_r0.3R_at(0.5R,0)".into(), shapes: vec![Shape::Disc { x: 0.5 * r, y: 0.0, r: 0.3 * r }] },
        Phantom { name: "annulus_0.7R-1.0R".into(), shapes: vec![Shape::Annulus { r0: 0.7 * r, r1: 1.01 * r }] },
        Phantom { name: "stratified_lower_half".into(), shapes: vec![Shape::Below { y0: 0.0 }] },
        Phantom {
            name: "two_discs_r0.2R_at(0,+-0.5R)".into(),
            shapes: vec![Shape::Disc { x: 0.0, y: 0.5 * r, r: 0.2 * r }, Shape::Disc { x: 0.0, y: -0.5 * r, r: 0.2 * r }],
        },
    ]
}

/// A phantom's forward data: name, capacitances (F/m, 2D) and true image.
pub struct PhantomCaps {
    pub name: String,
    pub caps: Vec<f64>,
    pub image: Vec<f64>,
}

/// Forward capacitances (F/m, pair order) of the empty sensor, the full one
/// (`eps_high` everywhere) and the standard phantoms at `eps_high` inside.
pub fn phantom_caps(s: &Sensor, fem: &Fem, eps_high: f64) -> Result<(Vec<f64>, Vec<f64>, Vec<PhantomCaps>)> {
    let el = s.eps_low();
    let n_int = fem.interior.len();
    let empty = pair_vector(&fem.solve(&fem.element_eps(&vec![el; n_int]))?.c);
    let full = pair_vector(&fem.solve(&fem.element_eps(&vec![eps_high; n_int]))?.c);
    let grid = PixelGrid::new(s.pixels, s.inner_radius_m);
    let mut out = Vec::new();
    for ph in standard_phantoms(s.inner_radius_m) {
        let fr = ph.element_fraction(fem);
        let eps: Vec<f64> = fr.iter().map(|f| el + f * (eps_high - el)).collect();
        let caps = pair_vector(&fem.solve(&fem.element_eps(&eps))?.c);
        out.push(PhantomCaps { name: ph.name.clone(), caps, image: ph.pixel_image(&grid) });
    }
    Ok((empty, full, out))
}

/// `spoutlab ect phantoms`: CAPS.csv (pF/m) of empty, full and the standard
/// phantoms, with Gaussian noise of std `noise` x (full - empty) per pair
/// (seeded), and their true images in OUT.truth.csv (`label,row,col,g`).
pub fn phantoms_command(sensor: &Path, out: &Path, eps_high: Option<f64>, noise: f64, seed: u64) -> Result<()> {
    let s = Sensor::load(sensor)?;
    let fem = Fem::new(&s, s.mesh_h())?;
    let eh = eps_high.unwrap_or(s.eps_high());
    let (empty, full, ph) = phantom_caps(&s, &fem, eh)?;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut labels = Vec::new();
    let mut frames = Vec::new();
    for p in &ph {
        labels.push(p.name.clone());
        frames.push(
            p.caps
                .iter()
                .zip(empty.iter().zip(&full))
                .map(|(c, (l, h))| (c + if noise > 0.0 { Normal::new(0.0, noise * (h - l)).unwrap().sample(&mut rng) } else { 0.0 }) * 1e12)
                .collect::<Vec<f64>>(),
        );
    }
    let e12: Vec<f64> = empty.iter().map(|c| c * 1e12).collect();
    let f12: Vec<f64> = full.iter().map(|c| c * 1e12).collect();
    caps::write(out, s.electrodes, &e12, &f12, &labels, &frames)?;
    let grid = PixelGrid::new(s.pixels, s.inner_radius_m);
    let tp = out.with_extension("truth.csv");
    super::series::write_pixel_table(&tp, &["g"], s.pixels, &labels, &grid.active_idx, |j, _, p, v| v[0] = ph[j].image[p])?;
    println!("{} nodes; wrote {} and {}", fem.n_nodes(), out.display(), tp.display());
    Ok(())
}
