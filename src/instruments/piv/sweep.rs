//! `spoutlab piv sweep`: error versus analysis time over the final window
//! size and the number of passes (instruments.md, Scoring), on synthetic
//! pairs with exact truth (1280 x 608 px, ppp 0.02, 3 px particles,
//! 1% read noise): a uniform 0.3 px shift and a Lamb-Oseen vortex (rc 120
//! px, 6 px peak). Writes piv_sweep.csv and piv_sweep.png.

use super::analyze::{analyze, Settings};
use super::synth::{generate, Field, SynthParams};
use crate::plot::{chart, Axes, Series};
use anyhow::Result;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

pub fn sweep(out: &Path, quick: bool) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let fields = [("uniform_0.3px", Field::Uniform { dx: 0.3, dy: 0.3 }), ("lamb_oseen", Field::Lamb { rc: 120.0, vmax: 6.0, dx: 0.0, dy: 0.0 })];
    let windows: &[usize] = if quick { &[32] } else { &[16, 24, 32, 48, 64] };
    let passes: &[usize] = if quick { &[1, 3] } else { &[1, 2, 3, 4] };
    let reps = if quick { 1 } else { 3 };
    let mut csv = String::from("field,window_px,passes,vectors,rms_px,bias_u_px,cpu_s,wall_s\n");
    let mut series = Vec::new();
    for (name, field) in fields {
        let p = SynthParams { field, noise: 0.01, seed: 21, ..SynthParams::default() };
        let pr = generate(&p);
        for &np in passes {
            let mut pts = Vec::new();
            for &w in windows {
                let set = Settings { window: w, passes: np, ..Settings::default() };
                let _ = analyze(&pr.a, &pr.b, &set).map_err(|e| anyhow::anyhow!(e))?;
                let (mut cpu, mut wall) = (f64::INFINITY, f64::INFINITY);
                let mut vf = None;
                for _ in 0..reps {
                    let c0 = crate::runtime::clock::process_cpu_s();
                    let t0 = Instant::now();
                    vf = Some(analyze(&pr.a, &pr.b, &set).map_err(|e| anyhow::anyhow!(e))?);
                    wall = wall.min(t0.elapsed().as_secs_f64());
                    cpu = cpu.min(crate::runtime::clock::process_cpu_s() - c0);
                }
                let vf = vf.unwrap();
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
                let rms = (s2 / n).sqrt();
                let _ = writeln!(csv, "{name},{w},{np},{},{rms:.5},{:.5},{cpu:.4},{wall:.4}", vf.x.len(), su / n);
                println!("{name:14} window {w:3} passes {np}: {:5} vectors, RMS {rms:.4} px, CPU {:.1} ms, wall {:.1} ms", vf.x.len(), cpu * 1e3, wall * 1e3);
                pts.push((cpu.max(1e-3), rms));
            }
            series.push(Series::markers(format!("{name}, {np} pass(es)"), pts));
        }
    }
    crate::io::atomic::write_atomic(&out.join("piv_sweep.csv"), csv.as_bytes())?;
    chart(
        &out.join("piv_sweep.png"),
        "PIV: RMS error vs analysis time (windows 16-64 px, 1-4 passes)",
        "analysis CPU time per pair (s, min of 3)",
        "RMS error (px)",
        &series,
        Axes { log_x: true, log_y: true },
    )?;
    println!("wrote {} and {}", out.join("piv_sweep.csv").display(), out.join("piv_sweep.png").display());
    Ok(())
}
