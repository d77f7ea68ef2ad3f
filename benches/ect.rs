//! Criterion benchmarks of the ECT reconstruction (docs/ect.md,
//! "Validation"): batched projected Landweber (110 iterations, default
//! step) on the default sensor's cached S, in the symmetry-adapted layout
//! with SIMD on and off and on the plain path, and one tile of the f32
//! micro-kernel.
//!
//!     cargo bench --bench ect

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use spoutlab::instruments::ect::kernel::{Packed, LANES};
use spoutlab::instruments::ect::recon::{Method, Recon};
use spoutlab::instruments::ect::sensitivity::load_or_compute;
use spoutlab::instruments::ect::sensor::Sensor;
use spoutlab::instruments::ect::symmetry::Layout;
use std::hint::black_box;
use std::path::Path;

/// Frames per batch (one rayon block).
const FRAMES: usize = 512;

fn landweber(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sensor = Sensor::load(&root.join("instruments/ect_seed.toml")).expect("seed sensor");
    let (model, _) = load_or_compute(&root.join("calibration"), &sensor).expect("S");
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
    let nd = Normal::new(0.1, 0.1).unwrap();
    let lam = faer::Mat::<f64>::from_fn(model.n_pairs, FRAMES, |_, _| nd.sample(&mut rng));
    let recon = |layout| Recon::with_layout(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx, layout);
    let (sym, plain) = (recon(Layout::default()), recon(Layout { symmetry: false, ..Layout::default() }));
    let m = Method::Landweber { iterations: 110, alpha: sym.default_alpha(), project: true };
    let mut g = c.benchmark_group("ect_landweber_512_frames");
    g.sample_size(10);
    g.bench_function("symmetry_simd", |b| b.iter(|| black_box(sym.reconstruct(lam.as_ref(), m, true).unwrap())));
    g.bench_function("symmetry_scalar", |b| b.iter(|| spoutlab::simd::with_enabled(false, || black_box(sym.reconstruct(lam.as_ref(), m, true).unwrap()))));
    g.bench_function("plain", |b| b.iter(|| black_box(plain.reconstruct(lam.as_ref(), m, true).unwrap())));
    g.finish();
}

fn kernel(c: &mut Criterion) {
    // A block of the size of the largest irrep: 21 pairs x 203 orbits.
    let (m, k) = (21, 203);
    let a = Packed::new(m, k, |i, j| ((i * 7 + j * 3) % 11) as f32 / 11.0);
    let b: Vec<f32> = (0..k * LANES).map(|i| (i % 13) as f32 / 13.0).collect();
    let base = vec![0.5f32; m * LANES];
    let mut out = vec![0f32; m * LANES];
    let simd = spoutlab::simd::Avx2::get();
    c.bench_function("ect_kernel_tile_21x203", |bch| bch.iter(|| a.apply_tile(simd, black_box(&b), &mut out, Some(&base), -1.0)));
}

criterion_group!(benches, landweber, kernel);
criterion_main!(benches);
