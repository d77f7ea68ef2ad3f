//! Criterion benchmarks of the simulation's stages on the repository's
//! small cases, 1 thread: one DEM collision step of a settled bed
//! (`cases/settle_small.toml`, throughput in particle-steps), one gas step
//! and one coupled flow step of `cases/quickstart_gas.toml` (throughput in
//! cell-steps and particle-steps).
//!
//!     cargo bench --bench sim

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use spoutlab::config::load_case;
use spoutlab::sim::Simulation;
use std::path::Path;

fn build(case: &str) -> Simulation {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(case);
    let c = load_case(&path, &[]).expect("case");
    Simulation::build(&path, &c).expect("scene")
}

fn stages(c: &mut Criterion) {
    // One worker thread for the whole benchmark process.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(1).build_global();
    {
        let mut g = c.benchmark_group("sim_1_thread");
        g.sample_size(10);

        let mut bed = build("cases/settle_small.toml");
        bed.advance(4000).expect("settle");
        g.throughput(Throughput::Elements(bed.dem.p.len() as u64));
        g.bench_function("dem_step_settled_bed", |b| b.iter(|| bed.dem.step().expect("step")));

        let mut spout = build("cases/quickstart_gas.toml");
        let k = spout.granularity();
        spout.advance(20 * k).expect("start-up");
        let flow = spout.flow.as_mut().expect("[gas]");
        g.throughput(Throughput::Elements(flow.gas.grid.ncell() as u64));
        g.bench_function("gas_step", |b| b.iter(|| flow.gas.step().expect("gas step")));
        g.throughput(Throughput::Elements(spout.dem.p.len() as u64 * k));
        g.bench_function("flow_step", |b| b.iter(|| spout.advance(k).expect("flow step")));
        g.finish();
    }
}

criterion_group!(benches, stages);
criterion_main!(benches);
