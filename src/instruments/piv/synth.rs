//! `spoutlab piv synth`: analytic tracer-image pairs with exact truth
//! (standard Monte-Carlo synthetic PIV, Raffel et al. 2018, ch. 6).
//!
//! Conventions (shared with the analysis, docs/piv.md "Conventions"): pixel
//! (row r, col c) is the unit square centred at (x = c, y = r); x right,
//! y down; displacements in px per frame pair, defined at the pair's
//! midpoint: a particle at midpoint X is drawn at X - d(X)/2 in frame A and
//! X + d(X)/2 in frame B, so the truth is d at the midpoint.
//!
//! Particle image: Gaussian with e^-2 diameter `diameter` (sigma = d/4)
//! integrated exactly over each pixel (separable erf form), peak intensity
//! I0 = imax exp(-8 z^2) with z ~ U(-1/2, 1/2) (Gaussian light sheet, no
//! out-of-plane motion). Optional background and Gaussian read noise
//! (tabulated quantiles of 16-bit uniforms, tails cut at 4.3 sigma), then
//! rounding and clipping to the bit depth.

use super::image::{write_npy_field, write_u16, Img};
use crate::error::InputError;
use anyhow::Result;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// An analytic displacement field, px per frame pair.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
#[serde(tag = "field", rename_all = "snake_case")]
pub enum Field {
    Uniform {
        dx: f64,
        dy: f64,
    },
    /// Lamb-Oseen vortex centred in the image: core radius rc (px), peak
    /// tangential displacement vmax (px) at r = 1.12092 rc; plus (dx, dy).
    Lamb {
        rc: f64,
        vmax: f64,
        dx: f64,
        dy: f64,
    },
    /// Sinusoidal shear u = amp sin(2 pi y / wavelength) + dx, v = dy.
    Shear {
        amp: f64,
        wavelength: f64,
        dx: f64,
        dy: f64,
    },
}

impl Field {
    /// Displacement at (x, y) for an image of w x h px.
    pub fn at(&self, x: f64, y: f64, w: usize, h: usize) -> (f64, f64) {
        let (xc, yc) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        match *self {
            Field::Uniform { dx, dy } => (dx, dy),
            Field::Lamb { rc, vmax, dx, dy } => {
                let (rx, ry) = (x - xc, y - yc);
                let r = (rx * rx + ry * ry).sqrt();
                if r < 1e-9 {
                    return (dx, dy);
                }
                let rmax = 1.120_916_3 * rc;
                let fmax = (1.0 - (-(rmax / rc).powi(2)).exp()) / rmax;
                let vt = vmax * ((1.0 - (-(r / rc).powi(2)).exp()) / r) / fmax;
                (-vt * ry / r + dx, vt * rx / r + dy)
            }
            Field::Shear { amp, wavelength, dx, dy } => (amp * (2.0 * std::f64::consts::PI * y / wavelength).sin() + dx, dy),
        }
    }
    /// An upper bound of |d| over the image, px.
    pub fn max_abs(&self, w: usize, h: usize) -> f64 {
        match *self {
            Field::Uniform { dx, dy } => dx.abs().max(dy.abs()),
            Field::Lamb { vmax, dx, dy, .. } => vmax.abs() + dx.abs().max(dy.abs()),
            Field::Shear { amp, dx, dy, .. } => amp.abs() + dx.abs() + dy.abs(),
        }
        .max(0.0 * (w + h) as f64)
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct SynthParams {
    pub width: usize,
    pub height: usize,
    /// Particles per pixel inside the image.
    pub ppp: f64,
    /// Particle image e^-2 diameter, px.
    pub diameter: f64,
    pub field: Field,
    /// Bit depth of the output (8, 12 or 16); full scale 2^bits - 1.
    pub bits: u32,
    /// Peak particle intensity, fraction of full scale.
    pub imax: f64,
    /// Read-noise standard deviation, fraction of full scale.
    pub noise: f64,
    /// Constant background, fraction of full scale.
    pub background: f64,
    /// Gaussian light-sheet intensity spread (false: all particles at imax).
    pub sheet: bool,
    pub seed: u64,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            width: 1280,
            height: 608,
            ppp: 0.02,
            diameter: 3.0,
            field: Field::Uniform { dx: 0.0, dy: 0.0 },
            bits: 16,
            imax: 0.7,
            noise: 0.0,
            background: 0.0,
            sheet: true,
            seed: 1,
        }
    }
}

impl SynthParams {
    /// Check the parameters (bad values name their `piv synth` flag).
    pub fn check(&self) -> Result<(), InputError> {
        let bad = |flag: &str, m: String| Err(InputError::arg(flag, m));
        if self.width < 16 || self.height < 16 || self.width > 20000 || self.height > 20000 {
            return bad("--width/--height", format!("image size {} x {} must be 16..20000 px", self.width, self.height));
        }
        if !(self.ppp > 0.0 && self.ppp <= 1.0) {
            return bad("--ppp", format!("ppp {} must be in (0, 1]", self.ppp));
        }
        if !(self.diameter >= 0.5 && self.diameter <= 30.0) {
            return bad("--diameter", format!("diameter {} px must be in [0.5, 30]", self.diameter));
        }
        if ![8, 12, 16].contains(&self.bits) {
            return bad("--bits", format!("bits {} must be 8, 12 or 16", self.bits));
        }
        for (n, v) in [("imax", self.imax), ("noise", self.noise), ("background", self.background)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(&format!("--{n}"), format!("{n} {v} must be in [0, 1]"));
            }
        }
        match self.field {
            Field::Lamb { rc, .. } if rc.is_nan() || rc <= 0.0 => bad("--rc", "must be > 0".into()),
            Field::Shear { wavelength, .. } if wavelength.is_nan() || wavelength <= 0.0 => bad("--wavelength", "must be > 0".into()),
            _ => Ok(()),
        }
    }
}

/// erf to ~1e-16 (series for small x, continued fraction complement).
pub fn erf64(x: f64) -> f64 {
    if x < 0.0 {
        return -erf64(-x);
    }
    if x < 2.5 {
        // Maclaurin series: erf x = 2/sqrt(pi) sum (-1)^n x^(2n+1) / (n! (2n+1))
        let mut term = x;
        let mut s = x;
        let x2 = x * x;
        let mut n = 0.0;
        loop {
            n += 1.0;
            term *= -x2 / n;
            let add = term / (2.0 * n + 1.0);
            s += add;
            if add.abs() <= 1e-17 * s.abs() || n > 200.0 {
                break;
            }
        }
        s * 2.0 / std::f64::consts::PI.sqrt()
    } else {
        // erfc by Lentz continued fraction
        let x2 = x * x;
        let mut f = x;
        let mut c = x;
        let mut d = 0.0;
        for k in 1..200 {
            let a = k as f64 / 2.0;
            d = x + a * d;
            d = 1.0 / d;
            c = x + a / c;
            let delta = c * d;
            f *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        1.0 - (-x2).exp() / (f * std::f64::consts::PI.sqrt())
    }
}

/// One particle in a frame: centre (px) and peak intensity (grey levels).
#[derive(Clone, Copy)]
pub struct Blob {
    pub x: f64,
    pub y: f64,
    pub i0: f32,
}

/// Pixel integrals of a unit-area 1-D Gaussian (sigma px) over the
/// k = 2 half + 1 pixels around a blob whose centre sits f px (f in
/// [-1/2, 1/2]) from the middle pixel's centre, tabulated at M + 1 offsets
/// and interpolated linearly between them (error <= max|f''|/(8 M^2) with
/// |f''| <= ~1/sigma^2 of the peak: < 2e-6 of the peak intensity for
/// M = 256, ~0.005 grey levels at 12 bits, far below one quantisation
/// step): two table rows per blob and axis instead of k + 1 erf
/// evaluations; one table (257 x k erf pairs) per generated pair.
pub struct Profiles {
    sigma: f64,
    half: isize,
    k: usize,
    v: Vec<f32>,
}

const PROFILE_M: usize = 256;

impl Profiles {
    /// The table for particle images of standard deviation sigma px,
    /// reaching 3 sigma + 1/2 px from the centre pixel.
    pub fn new(sigma: f64) -> Self {
        let half = (3.0 * sigma + 0.5).ceil() as isize;
        let k = (2 * half + 1) as usize;
        let inv = 1.0 / (std::f64::consts::SQRT_2 * sigma);
        let mut v = Vec::with_capacity((PROFILE_M + 1) * k);
        for o in 0..=PROFILE_M {
            let f = o as f64 / PROFILE_M as f64 - 0.5;
            let mut prev = erf64(((-half) as f64 - 0.5 - f) * inv);
            for i in 0..k {
                let next = erf64(((i as isize - half) as f64 + 0.5 - f) * inv);
                v.push((0.5 * (next - prev)) as f32);
                prev = next;
            }
        }
        Profiles { sigma, half, k, v }
    }
    #[inline(always)]
    fn at(&self, f: f32, out: &mut [f32]) {
        let u = ((f + 0.5) * PROFILE_M as f32).clamp(0.0, PROFILE_M as f32);
        let i = (u as usize).min(PROFILE_M - 1);
        let t = u - i as f32;
        let (a, b) = (&self.v[i * self.k..(i + 1) * self.k], &self.v[(i + 1) * self.k..(i + 2) * self.k]);
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            *o = x + t * (y - x);
        }
    }
}

/// Add pixel-integrated Gaussian particle images (sigma px) to `img`.
pub fn stamp_gaussians(img: &mut Img, blobs: &[Blob], profiles: &Profiles) {
    let (sigma, half, k) = (profiles.sigma, profiles.half, profiles.k);
    let norm = (2.0 * std::f64::consts::PI * sigma * sigma) as f32;
    let mut ex = vec![0f32; k];
    let mut ey = vec![0f32; k];
    let (w, h) = (img.w as isize, img.h as isize);
    for b in blobs {
        let cx = b.x.round() as isize;
        let cy = b.y.round() as isize;
        if cx + half < 0 || cy + half < 0 || cx - half >= w || cy - half >= h {
            continue;
        }
        let fx = (b.x - cx as f64) as f32;
        let fy = (b.y - cy as f64) as f32;
        profiles.at(fx, &mut ex);
        profiles.at(fy, &mut ey);
        // i0 * (integral over the pixel of exp(-r^2/2s^2)) = i0 * norm * ex * ey
        // (separable: outer product of the x and y pixel integrals)
        let a = b.i0 * norm;
        let (xa, ya) = (cx - half, cy - half);
        if xa >= 0 && ya >= 0 && xa + k as isize <= w && ya + k as isize <= h {
            // fully inside: no per-pixel bounds tests
            for (j, eyj) in ey.iter().enumerate() {
                let o = (ya as usize + j) * img.w + xa as usize;
                let row = &mut img.data[o..o + k];
                let ay = a * eyj;
                for (r, exi) in row.iter_mut().zip(ex.iter()) {
                    *r += ay * exi;
                }
            }
            continue;
        }
        for (j, eyj) in ey.iter().enumerate() {
            let yy = cy + j as isize - half;
            if yy < 0 || yy >= h {
                continue;
            }
            let row = &mut img.data[yy as usize * img.w..(yy as usize + 1) * img.w];
            let ay = a * eyj;
            for (i, exi) in ex.iter().enumerate() {
                let xx = cx + i as isize - half;
                if xx >= 0 && xx < w {
                    row[xx as usize] += ay * exi;
                }
            }
        }
    }
}

/// Standard normal quantiles at the 2^16 levels (i + 1/2) / 2^16: a
/// 16-bit uniform looked up here is a Gaussian deviate (tails cut at
/// +-4.3 sigma, variance 0.9998). Built once from the CDF Phi(x) =
/// (1 + erf(x / sqrt 2)) / 2 tabulated every 5e-5 on [-6, 6] and inverted
/// by linear interpolation (error < 1e-6 sigma).
fn normal_quantiles() -> &'static [f32] {
    static Q: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    Q.get_or_init(|| {
        const M: usize = 1 << 16;
        let h = 5e-5f64;
        let n = (12.0 / h) as usize;
        let mut out = Vec::with_capacity(M);
        let mut k = 0usize;
        let cdf = |i: usize| 0.5 * (1.0 + erf64((-6.0 + i as f64 * h) / std::f64::consts::SQRT_2));
        let (mut x0, mut c0) = (-6.0f64, cdf(0));
        let mut x1 = x0 + h;
        let mut c1 = cdf(1);
        for i in 0..M {
            let p = (i as f64 + 0.5) / M as f64;
            while c1 < p && k + 2 <= n {
                k += 1;
                x0 = x1;
                c0 = c1;
                x1 = -6.0 + (k + 1) as f64 * h;
                c1 = cdf(k + 1);
            }
            let t = if c1 > c0 { (p - c0) / (c1 - c0) } else { 0.0 };
            out.push((x0 + t * (x1 - x0)) as f32);
        }
        out
    })
}

/// Add background and read noise (std in grey levels), round and clip to
/// [0, fs]. Noise: Gaussian quantiles of 16-bit uniforms (four pixels per
/// 64-bit xoshiro256++ draw; see `normal_quantiles`). Rounding is to the
/// nearest integer by the 2^23 trick (ties to even; a tie has probability
/// zero with noise on), after the clip, so the pass over the pixels is
/// plain SIMD arithmetic; the table lookups fill a 64-pixel buffer first.
pub fn noise_and_quantise(img: &mut Img, background: f32, noise_std: f32, fs: f32, seed: u64) {
    /// (x + 2^23) - 2^23 is x rounded to an integer for 0 <= x < 2^23.
    const MAGIC: f32 = 8_388_608.0;
    let quant = |x: f32| (x.clamp(0.0, fs) + MAGIC) - MAGIC;
    if noise_std > 0.0 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let q = normal_quantiles();
        let mut buf = [0f32; 64];
        for chunk in img.data.chunks_mut(64) {
            let n = chunk.len();
            for b4 in buf[..n].chunks_mut(4) {
                let r: u64 = rng.random();
                for (l, b) in b4.iter_mut().enumerate() {
                    *b = q[((r >> (16 * l)) & 0xffff) as usize];
                }
            }
            for (v, g) in chunk.iter_mut().zip(&buf[..n]) {
                *v = quant(*v + background + g * noise_std);
            }
        }
    } else {
        for v in img.data.iter_mut() {
            *v = quant(*v + background);
        }
    }
}

/// A generated pair.
pub struct Pair {
    pub a: Img,
    pub b: Img,
    /// Particles drawn (including the margin).
    pub particles: usize,
}

/// Generate a pair (deterministic for a given seed).
pub fn generate(p: &SynthParams) -> Pair {
    let mut pair = Pair { a: Img::new(0, 0), b: Img::new(0, 0), particles: 0 };
    generate_into(p, &mut pair);
    pair
}

/// [`generate`] into the frames of an earlier pair: the same images, but a
/// loop over many pairs reuses two buffers instead of faulting in two fresh
/// 3 MB frames per pair (~20% of the time at 1280 x 608).
pub fn generate_into(p: &SynthParams, out: &mut Pair) {
    let (w, h) = (p.width, p.height);
    let sigma = p.diameter / 4.0;
    let dmax = p.field.max_abs(w, h);
    let margin = (dmax + 3.0 * sigma + 2.0).ceil();
    let (wm, hm) = (w as f64 + 2.0 * margin, h as f64 + 2.0 * margin);
    let n = (p.ppp * wm * hm).round() as usize;
    let fs = ((1u64 << p.bits) - 1) as f32;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(p.seed);
    let mut ba = Vec::with_capacity(n);
    let mut bb = Vec::with_capacity(n);
    for _ in 0..n {
        let x = rng.random::<f64>() * wm - margin - 0.5;
        let y = rng.random::<f64>() * hm - margin - 0.5;
        let z: f64 = rng.random::<f64>() - 0.5;
        let i0 = (p.imax * if p.sheet { (-8.0 * z * z).exp() } else { 1.0 }) as f32 * fs;
        let (dx, dy) = p.field.at(x, y, w, h);
        ba.push(Blob { x: x - 0.5 * dx, y: y - 0.5 * dy, i0 });
        bb.push(Blob { x: x + 0.5 * dx, y: y + 0.5 * dy, i0 });
    }
    let (ba, bb) = (in_row_order(ba, margin, hm), in_row_order(bb, margin, hm));
    let profiles = Profiles::new(sigma);
    let render = |img: &mut Img, blobs: &[Blob], s: u64| {
        (img.w, img.h) = (w, h);
        img.data.clear();
        img.data.resize(w * h, 0.0);
        stamp_gaussians(img, blobs, &profiles);
        noise_and_quantise(img, p.background as f32 * fs, p.noise as f32 * fs, fs, s);
    };
    let (a, b) = (&mut out.a, &mut out.b);
    rayon::join(|| render(a, &ba, p.seed ^ 0xA5A5_0001), || render(b, &bb, p.seed ^ 0x5A5A_0002));
    out.particles = n;
}

/// The blobs reordered by the image row of their centre (stable counting
/// sort over the rows -margin .. hm - margin): stamping then walks a frame
/// top to bottom and the rows a blob touches are still in cache from its
/// predecessors, instead of one random access into a 3 MB frame per blob.
fn in_row_order(blobs: Vec<Blob>, margin: f64, hm: f64) -> Vec<Blob> {
    let rows = hm.ceil() as usize + 2;
    let key = |b: &Blob| ((b.y + margin + 0.5).max(0.0) as usize).min(rows - 1);
    let mut start = vec![0usize; rows + 1];
    for b in &blobs {
        start[key(b) + 1] += 1;
    }
    for r in 0..rows {
        start[r + 1] += start[r];
    }
    let mut out = vec![Blob { x: 0.0, y: 0.0, i0: 0.0 }; blobs.len()];
    for b in blobs {
        let k = key(&b);
        out[start[k]] = b;
        start[k] += 1;
    }
    out
}

/// The truth field at every pixel centre, row-major (u, v) px.
pub fn truth_field(p: &SynthParams) -> Vec<[f64; 2]> {
    let (w, h) = (p.width, p.height);
    let mut out = Vec::with_capacity(w * h);
    for r in 0..h {
        for c in 0..w {
            let (u, v) = p.field.at(c as f64, r as f64, w, h);
            out.push([u, v]);
        }
    }
    out
}

/// `spoutlab piv synth --bench N [--bench-write DIR]`: a throughput
/// benchmark (`crate::bench::piv`).
#[derive(Debug, Clone)]
pub struct SynthBench {
    pub params: SynthParams,
    /// Pairs generated (seeds seed, seed + 1, ...).
    pub pairs: usize,
    /// Also write each pair as 16-bit TIFFs here.
    pub write_dir: Option<PathBuf>,
    pub prefix: String,
}

/// `spoutlab piv synth`: write PREFIX_a.EXT, PREFIX_b.EXT (16-bit TIFF or
/// PNG), PREFIX_truth.npy and PREFIX_meta.json into `out_dir`.
pub fn write_pair(p: &SynthParams, out_dir: &Path, prefix: &str, ext: &str) -> Result<()> {
    let sw = crate::runtime::clock::Stopwatch::start();
    let pair = generate(p);
    let tgen = sw.elapsed().wall_s;
    let base = out_dir.join(prefix);
    let name = |s: &str| PathBuf::from(format!("{}_{s}", base.display()));
    write_u16(&name(&format!("a.{ext}")), &pair.a)?;
    write_u16(&name(&format!("b.{ext}")), &pair.b)?;
    write_npy_field(&name("truth.npy"), p.width, p.height, &truth_field(p))?;
    let meta = serde_json::json!({
        "generator": "spoutlab piv synth", "version": env!("CARGO_PKG_VERSION"), "params": p,
        "particles_incl_margin": pair.particles,
        "convention": "pixel (r,c) centred at (x=c,y=r), x right, y down; particle at midpoint X drawn at X-d/2 in A and X+d/2 in B; truth = d at the midpoint, px per pair",
    });
    crate::io::atomic::write_atomic(&name("meta.json"), serde_json::to_string_pretty(&meta)?.as_bytes())?;
    println!(
        "wrote {}_a.{ext}, _b.{ext}, _truth.npy, _meta.json ({} particles incl. margin, generated in {:.1} ms)",
        base.display(),
        pair.particles,
        tgen * 1e3
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_known_values() {
        // erf(0.5), erf(1), erf(3): the series and the continued fraction
        // converge to ~1e-16; allow a few rounding steps of the sums
        for (x, e) in [(0.5, 0.520_499_877_813_046_5), (1.0, 0.842_700_792_949_714_9), (3.0, 0.999_977_909_503_001_4)] {
            assert!((erf64(x) - e).abs() < 1e-14, "erf({x}) = {}", erf64(x));
            assert_eq!(erf64(-x), -erf64(x));
        }
    }

    #[test]
    fn a_pixel_integrated_particle_holds_its_total_intensity() {
        // sum over pixels of one particle image = i0 * 2 pi sigma^2 (the
        // integral of the Gaussian), for any sub-pixel position: the stamp
        // reaches >= 4 sigma from the centre (loss < 1e-4) and the profile
        // table's interpolation error is < 2e-6
        let sigma = 0.75;
        let prof = Profiles::new(sigma);
        for (x, y) in [(10.0, 10.0), (10.3, 9.6), (9.5, 10.49)] {
            let mut img = Img::new(21, 21);
            stamp_gaussians(&mut img, &[Blob { x, y, i0: 1000.0 }], &prof);
            let total: f64 = img.data.iter().map(|v| *v as f64).sum();
            let exact = 1000.0 * 2.0 * std::f64::consts::PI * sigma * sigma;
            assert!((total - exact).abs() < 1e-3 * exact, "({x}, {y}): {total} vs {exact}");
        }
    }
}
