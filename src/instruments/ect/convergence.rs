//! `spoutlab ect convergence` (docs/ect.md, "Validation"): grid convergence
//! of the field model. Per mesh level (cells per inner radius): mesh size,
//! nodes, solve time, a few capacitances of the empty and full sensor and
//! the normalised capacitances [6.4] of the centred-disc phantom, their
//! largest change against the previous level, and the reciprocity error
//! max |C_ij - C_ji| / |C_ij| of the capacitance matrix.

use super::concentration::normalise;
use super::fem::{pair_vector, reciprocity_error, Fem};
use super::phantoms::standard_phantoms;
use super::sensor::Sensor;
use crate::io::table::{fmt::Fixed, fmt::Plain, fmt::Sci, TableWriter};
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use std::path::Path;

/// Largest |a - b| (relative: / |b|) over the entries.
fn max_change(a: &[f64], b: &[f64], relative: bool) -> f64 {
    a.iter().zip(b).map(|(a, b)| if relative { ((a - b) / b).abs() } else { (a - b).abs() }).fold(0.0, f64::max)
}

/// Solve the sensor file `sensor` at each mesh level and write
/// `out/convergence.csv`.
pub fn convergence_command(sensor: &Path, out: &Path, levels: &[f64]) -> Result<()> {
    let s0 = Sensor::load(sensor)?;
    std::fs::create_dir_all(out)?;
    let path = out.join("convergence.csv");
    let mut w = TableWriter::create(&path)?;
    w.header([
        "cells_per_radius",
        "h_mm",
        "nodes",
        "solve_s",
        "c12_empty_pF_m",
        "c13_empty",
        "c17_empty",
        "c11_self_empty",
        "c12_full",
        "c17_full",
        "lambda12_disc",
        "lambda17_disc",
        "max_rel_change_empty",
        "max_rel_change_full",
        "max_abs_change_lambda",
        "reciprocity",
    ])?;
    let mut prev: Option<(Vec<f64>, Vec<f64>, Vec<f64>)> = None;
    // Index of the electrode opposite electrode 1 (0-based).
    let opp = s0.electrodes / 2;
    for &lv in levels {
        let mut s = s0.clone();
        s.mesh_cells_per_radius = lv;
        let clock = Stopwatch::start();
        let fem = Fem::new(&s, s.mesh_h())?;
        let n_int = fem.interior.len();
        let se = fem.solve(&fem.element_eps(&vec![s.eps_low(); n_int]))?;
        let sf = fem.solve(&fem.element_eps(&vec![s.eps_high(); n_int]))?;
        let ph = &standard_phantoms(s.inner_radius_m)[0];
        let fr = ph.element_fraction(&fem);
        let sd = fem.solve(&fem.element_eps(&fr.iter().map(|f| s.eps_low() + f * (s.eps_high() - s.eps_low())).collect::<Vec<_>>()))?;
        let dt = clock.elapsed().wall_s;
        let (ce, cf, cd) = (pair_vector(&se.c), pair_vector(&sf.c), pair_vector(&sd.c));
        let lam: Vec<f64> = normalise(&cd, &ce, &cf);
        let (ch_e, ch_f, ch_l) = match &prev {
            Some((pe, pf, pl)) => (max_change(&ce, pe, true), max_change(&cf, pf, true), max_change(&lam, pl, false)),
            None => (f64::NAN, f64::NAN, f64::NAN),
        };
        let p = |v: f64| v * 1e12;
        let rec = reciprocity_error(&se.c);
        w.row(&(
            Plain(lv),
            Fixed::<4>(s.mesh_h() * 1e3),
            fem.n_nodes(),
            Fixed::<3>(dt),
            Fixed::<5>(p(se.c[0][1])),
            Fixed::<6>(p(se.c[0][2])),
            Fixed::<6>(p(se.c[0][opp])),
            Fixed::<5>(p(se.c[0][0])),
            Fixed::<5>(p(sf.c[0][1])),
            Fixed::<6>(p(sf.c[0][opp])),
            Fixed::<6>(lam[0]),
            Fixed::<6>(lam[opp - 1]),
            Sci::<2>(ch_e),
            Sci::<2>(ch_f),
            Sci::<2>(ch_l),
            Sci::<1>(rec),
        ))?;
        println!(
            "{lv} cells/R: h {:.4} mm, {} nodes, {dt:.3} s; C12 empty {:.5} pF/m, C1{} empty {:.6} pF/m; max change empty {ch_e:.2e}, full {ch_f:.2e}, lambda {ch_l:.2e}; reciprocity {rec:.1e}",
            s.mesh_h() * 1e3,
            fem.n_nodes(),
            p(se.c[0][1]),
            opp + 1,
            p(se.c[0][opp]),
        );
        prev = Some((ce, cf, lam));
    }
    w.finish()?;
    println!("wrote {}", path.display());
    Ok(())
}
