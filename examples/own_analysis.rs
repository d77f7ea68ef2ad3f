//! Your own PEPT locator and ECT reconstruction, run inside a spoutlab run
//! on the same raw data as the built-in analyses and scored against the
//! same truth (`docs/api.md`).
//!
//!     cargo run --release --example own_analysis [-- OUT_DIR]
//!
//! The locator is the plain least-squares point nearest to each sample of
//! lines of response (no rejection of scattered or random lines, which the
//! Birmingham method does); the reconstruction is a linear back-projection.
//! Both should score worse than the built-in ones: that is what the
//! comparison is for.

use anyhow::Result;
use spoutlab::prelude::*;

/// Least-squares point nearest to all `lines`: solve sum (I - d d^T) x =
/// sum (I - d d^T) p over the lines (point p, unit direction d).
fn nearest_point(lines: &[Lor]) -> Option<[f64; 3]> {
    let (mut a, mut b) = (nalgebra::Matrix3::<f64>::zeros(), V3::zeros());
    for l in lines {
        let (p1, p2) = (V3::from(l.p1), V3::from(l.p2));
        let d = (p2 - p1).normalize();
        let m = nalgebra::Matrix3::identity() - d * d.transpose();
        a += m;
        b += m * p1;
    }
    a.lu().solve(&b).map(|x| [x.x, x.y, x.z])
}

/// PEPT: consecutive samples of the run's sample size, one location each.
fn own_locator(raw: &PeptLors) -> Result<Vec<Location>> {
    let n = raw.sample.max(2);
    let mut out = Vec::new();
    for chunk in raw.lors.chunks_exact(n) {
        let Some(pos) = nearest_point(chunk) else { continue };
        let (t_first, t_last) = (chunk[0].t, chunk[n - 1].t);
        let t = chunk.iter().map(|l| l.t).sum::<f64>() / n as f64;
        out.push(Location { t, pos, error: f64::NAN, n_used: n as u32, t_first, t_last, valid: true });
    }
    Ok(out)
}

/// ECT: normalised capacitances lambda = (C - C_empty) / (C_full - C_empty),
/// back-projected K = S^T lambda / S^T 1 on the active pixels, and the
/// solids fraction by the parallel mixing rule eps_p = K * packed fraction.
fn own_back_projection(raw: &EctPlane) -> Result<Vec<Vec<f64>>> {
    let (s, active) = (&raw.recon.s, &raw.recon.active);
    let npix = raw.sensor.pixels * raw.sensor.pixels;
    let mut images = Vec::with_capacity(raw.frames.len());
    for c in raw.frames {
        let lam: Vec<f64> = (0..c.len()).map(|i| (c[i] - raw.empty[i]) / (raw.full[i] - raw.empty[i])).collect();
        let mut img = vec![0.0; npix];
        for (j, &p) in active.iter().enumerate() {
            let (num, den) = (0..lam.len()).fold((0.0, 0.0), |(n, d), i| (n + s[(i, j)] * lam[i], d + s[(i, j)]));
            img[p] = if den > 0.0 { (num / den).clamp(0.0, 1.0) * raw.sensor.packed_fraction } else { 0.0 };
        }
        images.push(img);
    }
    Ok(images)
}

fn main() -> Result<()> {
    let out = std::env::args().nth(1).unwrap_or_else(|| std::env::temp_dir().join("spoutlab_example_own_analysis").display().to_string());
    let mut analyses = Analyses::new();
    analyses.add::<Pept>(Named("least_squares", own_locator))?;
    analyses.add::<Ect>(Named("back_projection", own_back_projection))?;
    let opts = RunOptions {
        case_path: concat!(env!("CARGO_MANIFEST_DIR"), "/cases/examples/falling_column.toml").into(),
        out: Some(out.into()),
        force: true,
        quiet: true,
        ..Default::default()
    };
    let result = run_with(&opts, &mut analyses)?;
    let show = |inst: &str, key: &str| {
        let r = &result.report.instruments[inst];
        let own = r.analyses.values().next().and_then(|m| m.get(key)).cloned();
        println!("{inst:5} {key:32} built-in {:>10}   own {:>10}", fmt(r.metrics.get(key).cloned()), fmt(own));
    };
    show("pept", "location_rms_3d_mm");
    show("pept", "location_median_3d_mm");
    show("ect", "plane1_mean_map_correlation");
    show("ect", "plane1_frame_rel_error");
    println!("report: {}", result.out_dir.join("report.json").display());
    Ok(())
}

fn fmt(v: Option<serde_json::Value>) -> String {
    match v.and_then(|v| v.as_f64()) {
        Some(x) => format!("{x:.4}"),
        None => "-".into(),
    }
}
