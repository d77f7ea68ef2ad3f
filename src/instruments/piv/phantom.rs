//! Known-motion phantoms of a real bed snapshot (`spoutlab piv phantom`;
//! docs/piv.md, "Validation"):
//! frame A is a snapshot of a finished run (truth.h5), frame B the same
//! beads moved by a prescribed motion, so the displacement of every bead is
//! known exactly. Both frames go through the case's PIV emulator (render,
//! camera noise, analysis, truth, DIA, report) exactly as a run's pairs do;
//! the phantom adds `piv/phantom_truth.csv` with, per IA:
//! - exact_dx_px, exact_dy_px: the visible truth evaluated from the
//!   prescribed motion (pixel-weighted over the visible beads of A and B,
//!   each bead's displacement from the motion formula, not from the
//!   snapshots): must equal the emulator's vis_dx_px, vis_dy_px;
//! - centre_dx_px, centre_dy_px: the motion's continuum field at the IA
//!   centre at mid-pair (what a smooth-field PIV estimate aims at; differs
//!   from the visible truth where the field has gradients, because the
//!   beads' centres are not the IA's pixels).
//!
//! Motions (px in image axes, x right, y down; displacement per pair):
//! - shift: d = (dx, dy) everywhere;
//! - rotate: rigid rotation by `angle_deg` about (cx, cy) px;
//! - jet: dx = 0, dy = -amp exp(-((x - xc) / width)^2) (an upward
//!   Gaussian jet: a spout-like shear layer, max |grad| = 0.86 amp / width);
//! - ballistic: every bead moves with its snapshot velocity for dt (the
//!   camera's frame separation): the run's real velocities without the
//!   collisions within the pair.

use super::emulate::{render, Bead};
use super::grid::Grid;
use super::instrument::{build, PhantomBead};
use super::score::PivMetrics;
use crate::error::InputError;
use crate::io::table::fmt::Fixed;
use crate::io::table::TableWriter;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;

/// A prescribed motion, px per pair in image axes.
#[derive(Debug, Clone, Copy)]
pub enum Motion {
    Shift { dx: f64, dy: f64 },
    Rotate { angle_deg: f64, cx: f64, cy: f64 },
    Jet { amp: f64, xc: f64, width: f64 },
    Ballistic,
}

/// Image position (px) of bead k after the motion, from its frame-A image
/// position p (px) and velocity (m/s).
fn moved(m: Motion, p: [f64; 2], vel: [f64; 3], mag: f64, dt: f64) -> [f64; 2] {
    match m {
        Motion::Shift { dx, dy } => [p[0] + dx, p[1] + dy],
        Motion::Rotate { angle_deg, cx, cy } => {
            let (s, c) = angle_deg.to_radians().sin_cos();
            let (x, y) = (p[0] - cx, p[1] - cy);
            [cx + c * x - s * y, cy + s * x + c * y]
        }
        Motion::Jet { amp, xc, width } => [p[0], p[1] - amp * (-((p[0] - xc) / width).powi(2)).exp()],
        Motion::Ballistic => [p[0] + vel[0] * dt * mag, p[1] - vel[2] * dt * mag],
    }
}

/// The continuum displacement field at mid-pair position X (px), where
/// the motion defines one (None for ballistic).
fn centre_field(m: Motion, x: [f64; 2]) -> Option<[f64; 2]> {
    match m {
        Motion::Shift { dx, dy } => Some([dx, dy]),
        Motion::Rotate { angle_deg, cx, cy } => {
            // X_m - C = (R + I)/2 (X_A - C), d = (R - I)(X_A - C)
            let (s, c) = angle_deg.to_radians().sin_cos();
            let (a, b) = ((1.0 + c) / 2.0, s / 2.0); // (R+I)/2 = [[a, -b], [b, a]]
            let det = a * a + b * b;
            let (xm, ym) = (x[0] - cx, x[1] - cy);
            let (xa, ya) = ((a * xm + b * ym) / det, (-b * xm + a * ym) / det);
            Some([(c - 1.0) * xa - s * ya, s * xa + (c - 1.0) * ya])
        }
        Motion::Jet { amp, xc, width } => Some([0.0, -amp * (-((x[0] - xc) / width).powi(2)).exp()]),
        Motion::Ballistic => None,
    }
}

/// Run the phantom: snapshot nearest `time_s` of `truth_h5`, the case's
/// `[instruments.piv]` emulator, outputs under `out` (out/piv, out/plots,
/// out/report.json). Returns the report's PIV metrics.
pub fn run_phantom(case_path: &Path, overrides: &[String], truth_h5: &Path, time_s: f64, motion: Motion, out: &Path) -> Result<PivMetrics> {
    let case = crate::config::load::load_case(case_path, overrides)?;
    let table = case.instruments.get("piv").ok_or_else(|| InputError::new(case_path, "instruments.piv", "the case has no PIV instrument"))?;
    let mut em = build(case_path, &case, table, "instruments.piv")?;
    let cam = em.camera().clone();
    let mag = cam.magnification_px_per_m;
    let dt = cam.dt();
    let snaps = crate::io::truth::read_snapshots(truth_h5)?;
    let snap = snaps
        .iter()
        .min_by(|a, b| (a.time_s - time_s).abs().total_cmp(&(b.time_s - time_s).abs()))
        .ok_or_else(|| InputError::new(truth_h5, "particles", "no snapshot"))?;
    let rho = case.species.first().map(|s| s.density_kg_m3).unwrap_or(2500.0);
    let depth_m = em.optics().depth_m;
    let mut a = Vec::with_capacity(snap.id.len());
    let mut b = Vec::with_capacity(snap.id.len());
    let mut disp = Vec::with_capacity(snap.id.len());
    for k in 0..snap.id.len() {
        let p = snap.position[k];
        let r = snap.radius[k];
        let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        let (px, py) = cam.project(p[0], p[2]);
        let q = moved(motion, [px, py], snap.velocity[k], mag, dt);
        // back to (x, z): x = (px + 1/2) / M + x0, z = z1 - (py + 1/2) / M
        let (dxm, dzm) = ((q[0] - px) / mag, -(q[1] - py) / mag);
        a.push(PhantomBead { pos: p, r, mass, id: snap.id[k] });
        b.push(PhantomBead { pos: [p[0] + dxm, p[1], p[2] + dzm], r, mass, id: snap.id[k] });
        disp.push([q[0] - px, q[1] - py]);
    }
    // exact truth per IA from the prescribed motion (independent of the
    // emulator's id matching and position differences)
    let beads = |v: &[PhantomBead]| -> Vec<Bead> {
        v.iter().enumerate().map(|(k, p)| Bead { x: p.pos[0], y: p.pos[1], z: p.pos[2], r: p.r, vel: [0.0; 3], index: k as u32, shade: 1.0 }).collect()
    };
    let mode = em.optics().mode;
    let ra = render(&cam, &beads(&a), depth_m, mode, 1);
    let rb = render(&cam, &beads(&b), depth_m, mode, 1);
    let set = em.settings();
    let g = Grid::new(cam.width_px, cam.height_px, set.window, set.overlap);
    let w = cam.width_px;
    let mut rows = Vec::with_capacity(g.len());
    for j in 0..g.ny {
        for i in 0..g.nx {
            let (x0, y0) = (g.x0 + i * g.step, g.y0 + j * g.step);
            let (mut su, mut sv, mut sw) = (0.0, 0.0, 0.0);
            for r in y0..y0 + g.win {
                for c in x0..x0 + g.win {
                    for vis in [ra.visible[r * w + c], rb.visible[r * w + c]] {
                        if vis != u32::MAX {
                            let d = disp[vis as usize];
                            su += d[0];
                            sv += d[1];
                            sw += 1.0;
                        }
                    }
                }
            }
            let cf = centre_field(motion, [g.xc(i), g.yc(j)]);
            let f = |v: Option<f64>| v.filter(|x| x.is_finite()).map(Fixed::<6>);
            let ex = if sw > 0.0 { (Some(su / sw), Some(sv / sw)) } else { (None, None) };
            rows.push(PhantomRow {
                pair: 0,
                x_px: Fixed(g.xc(i)),
                y_px: Fixed(g.yc(j)),
                exact_dx_px: f(ex.0),
                exact_dy_px: f(ex.1),
                centre_dx_px: f(cf.map(|c| c[0])),
                centre_dy_px: f(cf.map(|c| c[1])),
            });
        }
    }
    em.push_pair(snap.time_s, &a, snap.time_s + dt, &b);
    let dir = out.join("piv");
    let plots = out.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    let (rep, _) = em.finish_pairs(&dir, &plots, &mut crate::instruments::plugin::Analyses::default())?;
    let mut t = TableWriter::create(&dir.join("phantom_truth.csv"))?;
    for r in &rows {
        t.row(r)?;
    }
    t.finish()?;
    let js = serde_json::json!({
        "phantom": format!("{motion:?}"), "case": case_path.display().to_string(), "truth_h5": truth_h5.display().to_string(),
        "snapshot_time_s": snap.time_s, "metrics": crate::report::metrics_of(&rep),
    });
    crate::io::atomic::write_atomic(&out.join("report.json"), serde_json::to_string_pretty(&js)?.as_bytes())?;
    Ok(rep)
}

/// One row of phantom_truth.csv: IA centre (px), the exact visible truth
/// from the motion formula and the continuum field at the centre (px).
#[derive(Serialize)]
struct PhantomRow {
    pair: usize,
    x_px: Fixed<2>,
    y_px: Fixed<2>,
    exact_dx_px: Option<Fixed<6>>,
    exact_dy_px: Option<Fixed<6>>,
    centre_dx_px: Option<Fixed<6>>,
    centre_dy_px: Option<Fixed<6>>,
}

/// The headline scores of a phantom run, one per line, and where it wrote.
pub fn print_summary(m: &PivMetrics, out: &Path) {
    let v = m.scores.as_ref().map(|s| &s.vectors);
    let get = |f: fn(&super::score::VectorMetrics) -> f64| v.map(f).unwrap_or(f64::NAN);
    for (k, x) in [
        ("piv_rms_px", get(|v| v.piv_rms_px)),
        ("piv_bias_u_px", get(|v| v.piv_bias_u_px)),
        ("piv_bias_v_px", get(|v| v.piv_bias_v_px)),
        ("piv_frac_within_0p1px", get(|v| v.piv_frac_within_0p1px)),
        ("piv_frac_within_0p5px", get(|v| v.piv_frac_within_0p5px)),
        ("piv_valid_fraction", get(|v| v.piv_valid_fraction)),
    ] {
        println!("{k} {x:.4}");
    }
    println!("wrote {}/piv, {}/report.json", out.display(), out.display());
}
