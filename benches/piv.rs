//! Criterion benchmark of the PIV analysis (docs/piv.md, "Speed"): one
//! synthetic 1280 x 608 px pair (ppp 0.02, 3 px particles, 1% read noise,
//! a Lamb-Oseen vortex), the default 64 -> 32 -> 32 px analysis with 50%
//! overlap, one reused workspace; with SIMD and with it switched off.
//!
//!     cargo bench --bench piv

use criterion::{criterion_group, criterion_main, Criterion};
use spoutlab::instruments::piv::analyse::{analyse_with, Workspace};
use spoutlab::instruments::piv::settings::Settings;
use spoutlab::instruments::piv::synth::{generate, Field, SynthParams};
use std::hint::black_box;

fn piv_analysis(c: &mut Criterion) {
    let p = SynthParams { field: Field::Lamb { rc: 120.0, vmax: 6.0, dx: 0.0, dy: 0.0 }, noise: 0.01, seed: 21, ..SynthParams::default() };
    let pair = generate(&p);
    let set = Settings::default();
    let mut g = c.benchmark_group("piv");
    g.sample_size(20);
    for simd in [true, false] {
        let name = if simd { "analyse_1280x608_64_32_32" } else { "analyse_1280x608_64_32_32_no_simd" };
        let mut ws = Workspace::default();
        g.bench_function(name, |b| b.iter(|| spoutlab::simd::with_enabled(simd, || black_box(analyse_with(&mut ws, &pair.a, &pair.b, &set).unwrap()))));
    }
    g.finish();
}

criterion_group!(benches, piv_analysis);
criterion_main!(benches);
