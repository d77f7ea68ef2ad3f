//! Criterion benchmark of the Birmingham locator (docs/pept.md, Birmingham
//! method) on a synthetic LoR set: a tracer on a 50 mm circle at 1 rev/s
//! seen by the built-in `pept_forte` camera at 20 000 LoRs/s for 1 s, with
//! 10 % random and 10 % scattered lines, located in samples of 200 lines at
//! f_opt 0.5 and `auto`. Throughput is in locations per second.
//!
//!     cargo bench --bench pept

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use spoutlab::instruments::pept::birmingham::{locate_all, prepare, Fopt, LocateOpts};
use spoutlab::instruments::pept::camera::{load_camera, Camera};
use spoutlab::instruments::pept::emulate::{activity_for_rate, emulate, EmuParams};
use spoutlab::instruments::pept::track::AnalyticPath;
use std::hint::black_box;

fn locate(c: &mut Criterion) {
    let def = load_camera("pept_forte", None, "camera").expect("built-in camera");
    let cam = Camera::centred(def, [0.0; 3]);
    let path = AnalyticPath::Circle { centre: [0.0; 3], radius: 0.05, freq: 1.0 };
    let traj = path.sample(1.0, 1e-4);
    let p =
        EmuParams { activity_mbq: activity_for_rate(&cam, traj.pos[0], 20_000.0), random_fraction: 0.1, scatter_fraction: 0.1, seed: 1, ..Default::default() };
    let lines = prepare(&emulate(&traj, &cam, &p).lors);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("thread pool");
    let mut g = c.benchmark_group("pept_locate_1_thread");
    g.sample_size(20);
    for fopt in [Fopt::Fixed(0.5), Fopt::Auto] {
        let o = LocateOpts { sample: 200, overlap: 0, fopt, max_error: None };
        g.throughput(Throughput::Elements(pool.install(|| locate_all(&lines, &o)).locations.len() as u64));
        g.bench_with_input(BenchmarkId::new("fopt", fopt), &o, |b, o| b.iter(|| pool.install(|| locate_all(black_box(&lines), o))));
    }
    g.finish();
}

criterion_group!(benches, locate);
criterion_main!(benches);
