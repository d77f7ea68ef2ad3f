//! `spoutlab piv sweep`: PIV error versus analysis time over the final
//! window size and the number of passes (docs/piv.md, "Sweep"), on
//! synthetic pairs with exact truth (1280 x 608 px, ppp 0.02, 3 px
//! particles, 1% read noise): a uniform 0.3 px shift and a Lamb-Oseen
//! vortex (rc 120 px, 6 px peak). RMS error (px) of the vectors at least
//! 32 px inside the frame; CPU and wall time per pair (s, minimum of 3
//! runs after a warm-up). Writes piv_sweep.csv and piv_sweep.png.

use crate::instruments::piv::analyse::{analyse, VectorField};
use crate::instruments::piv::settings::Settings;
use crate::instruments::piv::synth::{generate, Field, SynthParams};
use crate::io::table::fmt::Fixed;
use crate::io::table::TableWriter;
use crate::plot::{chart, Axes, Series};
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// One row of piv_sweep.csv.
#[derive(Serialize)]
struct Row {
    field: &'static str,
    window_px: usize,
    passes: usize,
    vectors: usize,
    rms_px: Fixed<5>,
    bias_u_px: Fixed<5>,
    cpu_s: Fixed<4>,
    wall_s: Fixed<4>,
}

/// RMS error and mean u error (px) of the vectors at least 32 px inside.
fn errors(vf: &VectorField, field: &Field, p: &SynthParams) -> (f64, f64) {
    let (mut s2, mut su, mut n) = (0.0, 0.0, 0.0);
    for k in 0..vf.x.len() {
        let (x, y) = (vf.x[k], vf.y[k]);
        if x < 32.0 || y < 32.0 || x > p.width as f64 - 32.0 || y > p.height as f64 - 32.0 {
            continue;
        }
        let (tu, tv) = field.at(x, y, p.width, p.height);
        s2 += (vf.u[k] - tu).powi(2) + (vf.v[k] - tv).powi(2);
        su += vf.u[k] - tu;
        n += 1.0;
    }
    ((s2 / n).sqrt(), su / n)
}

pub fn sweep(out: &Path, quick: bool) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let fields = [("uniform_0.3px", Field::Uniform { dx: 0.3, dy: 0.3 }), ("lamb_oseen", Field::Lamb { rc: 120.0, vmax: 6.0, dx: 0.0, dy: 0.0 })];
    let windows: &[usize] = if quick { &[32] } else { &[16, 24, 32, 48, 64] };
    let passes: &[usize] = if quick { &[1, 3] } else { &[1, 2, 3, 4] };
    let reps = if quick { 1 } else { 3 };
    let csv_path = out.join("piv_sweep.csv");
    let mut table = TableWriter::create(&csv_path)?;
    let mut series = Vec::new();
    for (name, field) in fields {
        let p = SynthParams { field, noise: 0.01, seed: 21, ..SynthParams::default() };
        let pr = generate(&p);
        for &np in passes {
            let mut pts = Vec::new();
            for &w in windows {
                let set = Settings { window: w, passes: np, ..Settings::default() };
                let _ = analyse(&pr.a, &pr.b, &set)?;
                let (mut cpu, mut wall) = (f64::INFINITY, f64::INFINITY);
                let mut vf = None;
                for _ in 0..reps {
                    let sw = Stopwatch::start();
                    vf = Some(analyse(&pr.a, &pr.b, &set)?);
                    let e = sw.elapsed();
                    wall = wall.min(e.wall_s);
                    cpu = cpu.min(e.cpu_s);
                }
                let vf = vf.expect("reps >= 1");
                let (rms, bias_u) = errors(&vf, &field, &p);
                let row = Row {
                    field: name,
                    window_px: w,
                    passes: np,
                    vectors: vf.x.len(),
                    rms_px: Fixed(rms),
                    bias_u_px: Fixed(bias_u),
                    cpu_s: Fixed(cpu),
                    wall_s: Fixed(wall),
                };
                table.row(&row)?;
                println!("{name:14} window {w:3} passes {np}: {:5} vectors, RMS {rms:.4} px, CPU {:.1} ms, wall {:.1} ms", vf.x.len(), cpu * 1e3, wall * 1e3);
                pts.push((cpu.max(1e-3), rms));
            }
            series.push(Series::markers(format!("{name}, {np} pass(es)"), pts));
        }
    }
    table.finish()?;
    chart(
        &out.join("piv_sweep.png"),
        "PIV: RMS error vs analysis time (windows 16-64 px, 1-4 passes)",
        "analysis CPU time per pair (s, min of 3)",
        "RMS error (px)",
        &series,
        Axes { log_x: true, log_y: true },
    )?;
    println!("wrote {} and {}", csv_path.display(), out.join("piv_sweep.png").display());
    Ok(())
}
