//! `spoutlab ect bench` (docs/ect.md, "Validation"): batched projected
//! Landweber throughput on a sensor's S (from the cache or computed) for
//! random normalised capacitances, in frames per second of wall time and per
//! CPU-second, with the Landweber layout chosen by flags (symmetry-adapted
//! blocks, diagonal-mirror split, sub-block size). SIMD follows the process
//! switch (`SPOUTLAB_NO_SIMD=1`). The checksum |K| identifies the result.

use crate::instruments::ect::cli::BenchArgs;
use crate::instruments::ect::recon::{Method, Recon};
use crate::instruments::ect::sensitivity::load_or_compute;
use crate::instruments::ect::sensor::Sensor;
use crate::instruments::ect::symmetry::Layout;
use crate::runtime::clock::Stopwatch;
use anyhow::Result;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// Run the bench.
pub fn run(args: &BenchArgs) -> Result<()> {
    let s = Sensor::load(&args.sensor)?;
    let (model, _) = load_or_compute(&args.cache_dir, &s)?;
    let layout = Layout { symmetry: !args.no_symmetry, diagonal: !args.no_d4, sub_block: args.sub_block };
    let recon = Recon::with_layout(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx, layout);
    let (frames, iterations) = (args.frames, args.iterations);
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
    let nd = Normal::new(0.1, 0.1).unwrap();
    let lam = faer::Mat::<f64>::from_fn(model.n_pairs, frames, |_, _| nd.sample(&mut rng));
    let m = Method::Landweber { iterations, alpha: recon.default_alpha(), project: true };
    println!("layout: {}; SIMD {}", recon.describe_layout(), if crate::simd::enabled() { "AVX2+FMA" } else { "off" });
    let clock = Stopwatch::start();
    let k = recon.reconstruct(lam.as_ref(), m, true)?;
    let t = clock.elapsed();
    println!(
        "landweber {iterations} it, {frames} frames, {} threads: wall {:.3} s -> {:.0} frames/s; cpu {:.3} s -> {:.0} frames per cpu-s (checksum {:.6})",
        rayon::current_num_threads(),
        t.wall_s,
        frames as f64 / t.wall_s,
        t.cpu_s,
        frames as f64 / t.cpu_s.max(1e-9),
        k.norm_l2()
    );
    Ok(())
}
