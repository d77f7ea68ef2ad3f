//! The parallel gas step (`docs/gas.md`, Speed): block-coloured
//! Gauss-Seidel in the multigrid smoother and the momentum sweeps, chunked
//! vector kernels with fixed partial-sum orders. Same bits for any thread
//! count, the same pressure as the direct solve.

mod common_gas;

use common_gas::{build, glass_header};
use spoutlab::config::parse_case;
use spoutlab::gas::grid::Grid;
use spoutlab::gas::solver::{GasParams, GasSystem};
use std::path::Path;

/// A 0.03 x 0.02 x 0.3 m column on 16 x 2 x 200 = 6400 cells (above the
/// 4096 cells from which sweeps run in blocks) with a spout, 1 m/s
/// background; `count` beads.
fn column(count: usize, solver: &str) -> String {
    format!(
        r#"{}
[[placement]]
species = "glass"
count = {count}
method = "random"
region_min_m = [0.0, 0.0, 0.02]
region_max_m = [0.03, 0.02, 0.1]
[time]
dt_coll_s = 1.0e-5
end_s = 0.1
[gas]
cells = [16, 2, 200]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.0
pressure_solver = "{solver}"
kernel_radii = 2.0
[[gas.inlet]]
name = "spout"
min_m = [0.0131, 0.0]
max_m = [0.0169, 0.02]
velocity_m_s = 20.0
"#,
        glass_header("column", [0.03, 0.02, 0.3], r#""x-", "x+", "y-", "y+", "z-", "z+""#, 3e-3, 1e4, 0.3)
    )
}

fn gas_only(text: &str) -> GasSystem {
    let case = parse_case(Path::new("t.toml"), text, &[]).unwrap_or_else(|e| panic!("{e}"));
    let g = case.gas.as_ref().unwrap();
    GasSystem::new(Grid::from_case(&case, g), GasParams::from_case(g, case.gravity_m_s2))
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn gas_step_is_bit_identical_on_1_2_and_3_threads_and_agrees_with_cholesky() {
    let text = column(1, "mgpcg");
    let run = |threads: usize, text: &str| {
        in_pool(threads, || {
            let mut g = gas_only(text);
            for _ in 0..40 {
                g.step().unwrap();
            }
            (g.p.clone(), g.vel.clone(), g.parallel_blocks())
        })
    };
    let (p1, v1, blocks) = run(1, &text);
    // The parallel paths are in use: 8 blocks in the smoother's fine level
    // and in the x and z momentum sweeps (the y rows are fewer than 4096).
    assert_eq!(blocks.0, 8, "{blocks:?}");
    assert_eq!((blocks.1[0], blocks.1[2]), (8, 8), "{blocks:?}");
    for t in [2, 3] {
        let (p, v, _) = run(t, &text);
        assert!(same_bits(&p1, &p), "pressure differs on {t} threads");
        assert!((0..3).all(|d| same_bits(&v1[d], &v[d])), "velocity differs on {t} threads");
    }
    // Same physics as the direct solve: 40 steps at tolerance 1e-6 per step.
    let (pc, _, _) = run(1, &column(1, "cholesky"));
    let scale = pc.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = p1.iter().zip(&pc).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(diff < 1e-4 * scale, "max |p - p_chol| = {diff} of {scale}");
}

#[test]
fn coupled_steps_on_a_large_grid_are_bit_identical_on_1_and_2_threads() {
    let text = column(400, "mgpcg");
    let run = |threads: usize| {
        in_pool(threads, || {
            let (_c, mut sim, mut cfd) = build(&text, &[]);
            for _ in 0..15 {
                cfd.flow_step(&mut sim).unwrap();
            }
            (cfd.gas.p.clone(), sim.p.pos.clone(), sim.p.vel.clone())
        })
    };
    let (p1, x1, u1) = run(1);
    let (p2, x2, u2) = run(2);
    assert!(same_bits(&p1, &p2));
    let flat = |v: &[spoutlab::dem::contact::V3]| v.iter().flat_map(|a| [a.x, a.y, a.z]).collect::<Vec<f64>>();
    assert!(same_bits(&flat(&x1), &flat(&x2)));
    assert!(same_bits(&flat(&u1), &flat(&u2)));
}
