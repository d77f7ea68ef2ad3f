//! `spoutlab ect reconstruct` (docs/ect.md, "Reconstruction"): CAPS.csv ->
//! IMAGE.csv (and optionally the mean/RMS maps, profile and tomograms) by
//! the analysis of [`super::analyse`], with a fixed method, the method of
//! smallest residual [6.6] (`--select`) or Landweber stopped per frame by
//! the discrepancy principle (`--discrepancy`: residual |lambda - S K| <=
//! tau delta, delta = sqrt(sum_m sigma_m^2) the noise norm of lambda).

use super::analyse::{analyse, analyse_discrepancy, best, default_candidates, normalise_frames, select, MethodSpec};
use super::caps::{self, Caps};
use super::concentration::Concentration;
use super::recon::{Method, Recon, ReconError, DEFAULT_RELAXATION_FACTOR};
use super::sensitivity::load_or_compute;
use super::sensor::Sensor;
use super::series::{plot_map, write_image, write_series, ImageGeometry};
use crate::error::InputError;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Tolerance on K in [0, 1] for a candidate of `--select` to be admissible.
const SELECT_TOLERANCE: f64 = 0.02;
/// Tomograms written with `--maps`.
const MAP_TOMOGRAMS: usize = 8;

/// How many Landweber iterations to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stopping {
    /// The method as given.
    Fixed,
    /// The candidate of smallest mean residual among admissible images.
    Select,
    /// Per frame, the discrepancy principle with factor `tau`; the noise std
    /// of lambda per pair is `noise` or, when None, estimated from repeated
    /// calibration rows.
    Discrepancy { noise: Option<f64>, tau: f64 },
}

/// One `ect reconstruct` request.
#[derive(Debug, Clone)]
pub struct ReconstructOptions {
    pub caps: PathBuf,
    pub sensor: PathBuf,
    pub out: PathBuf,
    pub method: MethodSpec,
    pub concentration: Concentration,
    pub stopping: Stopping,
    /// Also write mean/RMS maps, the central-row profile and plots here.
    pub maps: Option<PathBuf>,
    /// Cache folder for S.
    pub cache_dir: PathBuf,
}

/// The Landweber step of `method`, refused (naming `--relaxation`) outside
/// (0, 2/sigma_max^2).
fn check_step(method: Method, recon: &Recon) -> Result<(), InputError> {
    if let Method::Landweber { alpha, .. } = method {
        let limit = 2.0 / recon.sigma2;
        if !(alpha.is_finite() && alpha > 0.0 && alpha < limit) {
            return Err(InputError::arg(
                "--relaxation",
                format!(
                    "{alpha} is not in (0, 2/sigma_max(S)^2 = {limit:.4}): Landweber would diverge (sigma_max = {:.4}; the default is {:.4})",
                    recon.sigma2.sqrt(),
                    DEFAULT_RELAXATION_FACTOR / recon.sigma2
                ),
            ));
        }
    }
    Ok(())
}

/// A refused step is bad input (`--relaxation`); divergence is not.
fn recon_error(caps: &Path, e: ReconError) -> anyhow::Error {
    match e {
        ReconError::UnstableStep { .. } => anyhow::Error::new(InputError::new(caps, "--relaxation", e.to_string())),
        other => anyhow::Error::new(other),
    }
}

/// The noise norm delta of lambda and where it came from.
fn noise_norm(opts_noise: Option<f64>, c: &Caps, n_pairs: usize, caps_path: &Path) -> Result<(f64, &'static str), InputError> {
    let (sig, source) = match (opts_noise, c.noise_lambda()) {
        (Some(n), _) => (vec![n; n_pairs], "--noise"),
        (None, Some(v)) => (v, "from repeated calibration rows"),
        (None, None) => {
            return Err(InputError::new(
                caps_path,
                "--noise",
                "not given and not estimable: CAPS.csv has a single `empty` and a single `full` row (repeat them, or give --noise)",
            ))
        }
    };
    let delta = sig.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !delta.is_finite() || delta <= 0.0 {
        return Err(InputError::new(caps_path, "--noise", format!("estimated noise norm {delta} is not positive (repeated calibration rows are identical)")));
    }
    Ok((delta, source))
}

/// Run one `ect reconstruct`.
pub fn reconstruct_command(opts: &ReconstructOptions) -> Result<()> {
    let s = Sensor::load(&opts.sensor)?;
    let c = caps::read(&opts.caps, s.electrodes)?;
    let (model, _) = load_or_compute(&opts.cache_dir, &s)?;
    let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
    let mut m = opts.method.method(recon.sigma2);
    check_step(m, &recon)?;
    let conc = opts.concentration;
    let an = match opts.stopping {
        Stopping::Fixed | Stopping::Select => {
            if opts.stopping == Stopping::Select {
                let lam = normalise_frames(&recon, &c.frames, &c.empty, &c.full);
                let cands = select(&recon, lam.as_ref(), &default_candidates(recon.sigma2), SELECT_TOLERANCE);
                for cand in &cands {
                    let note = if cand.admissible { "" } else { "  (eps_p out of range)" };
                    println!("  {:<60} residual {:7.3} %{note}", cand.method.describe(recon.sigma2), cand.residual_percent);
                }
                m = best(&cands).ok_or_else(|| anyhow::anyhow!("no candidate keeps 0 <= eps_p <= alpha"))?;
                println!("selected: {}", m.describe(recon.sigma2));
            }
            analyse(&recon, &s, &c.frames, &c.empty, &c.full, m, conc).map_err(|e| recon_error(&opts.caps, e))?
        }
        Stopping::Discrepancy { noise, tau } => {
            let Method::Landweber { iterations, alpha, .. } = m else {
                return Err(InputError::arg("--discrepancy", "applies to --method landweber only").into());
            };
            let (delta, source) = noise_norm(noise, &c, recon.n_pairs, &opts.caps)?;
            let (an, stops) =
                analyse_discrepancy(&recon, &s, &c.frames, &c.empty, &c.full, iterations, alpha, tau * delta, conc).map_err(|e| recon_error(&opts.caps, e))?;
            let mut st = stops.clone();
            st.sort();
            let reached = stops.iter().filter(|&&x| x < iterations).count();
            println!(
                "discrepancy principle: noise norm delta = {delta:.4e} ({source}), tau = {tau}: stopping iteration median {} (min {}, max {}), {reached} of {} frames reached tau delta within {iterations}",
                st[st.len() / 2],
                st[0],
                st[st.len() - 1],
                st.len()
            );
            an
        }
    };
    let g = ImageGeometry { n: s.pixels, r: s.inner_radius_m, active: &model.grid.active };
    write_image(&opts.out, g, &recon, &c.labels, &an)?;
    if let Some(dir) = &opts.maps {
        write_series(dir, dir, "caps", g, &an.eps, None, s.packed_fraction)?;
        for j in 0..c.frames.len().min(MAP_TOMOGRAMS) {
            plot_map(&dir.join(format!("tomogram_{j:03}.png")), &format!("{}: eps_p", c.labels[j]), &an.eps[j], g.n, g.r, g.active, s.packed_fraction)?;
        }
    }
    let mr = an.residual.iter().sum::<f64>() / an.residual.len() as f64;
    println!(
        "{} frames, {} ({:.0} frames/s), mean residual {:.3} %; wrote {}",
        c.frames.len(),
        m.describe(recon.sigma2),
        c.frames.len() as f64 / an.recon_s.max(1e-9),
        mr,
        opts.out.display()
    );
    Ok(())
}
