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

#[test]
fn bench_coupled_reports_every_stage_and_rejects_a_case_without_gas() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("c.toml");
    std::fs::write(&case, column(300, "mgpcg")).unwrap();
    let json = dir.path().join("b.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_spoutlab"))
        .args(["bench", case.to_str().unwrap(), "--coupled", "--steps", "3", "--warmup", "1", "--threads", "1,2", "--out", json.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        assert_eq!(r["particles"], 300);
        assert_eq!(r["cells"], 6400);
        assert_eq!(r["flow_steps"], 3);
        // 10 collision steps per flow step; 3 flow steps of 1e-4 s.
        assert_eq!(r["substeps"], 10);
        assert!((r["simulated_s"].as_f64().unwrap() - 3e-4).abs() < 1e-15);
        for k in ["dem_ns_per_particle_step", "coupling_ns_per_particle_flow_step", "gas_ns_per_cell_step", "particle_steps_per_s"] {
            let v = r[k].as_f64().unwrap();
            assert!(v.is_finite() && v > 0.0, "{k} = {v}");
        }
        let shares: f64 = r["share_dem_gas_coupling"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
        assert!((shares - 1.0).abs() < 1e-12);
    }
    // --save-state / --from-state: the state after two warm-up flow steps,
    // loaded by a second bench with no warm-up and saved at once, comes
    // back byte for byte (without the load it would be the placement's).
    let (warm, again) = (dir.path().join("warm.bin"), dir.path().join("again.bin"));
    let bench = |extra: &[&str]| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_spoutlab"));
        c.args(["bench", case.to_str().unwrap(), "--coupled", "--steps", "1", "--threads", "1"]).args(extra);
        let out = c.output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    };
    bench(&["--warmup", "2", "--save-state", warm.to_str().unwrap()]);
    bench(&["--from-state", warm.to_str().unwrap(), "--save-state", again.to_str().unwrap()]);
    let (a, b) = (std::fs::read(&warm).unwrap(), std::fs::read(&again).unwrap());
    assert_eq!(a.len(), 300 * 72);
    assert!(a == b, "the loaded state was not used");
    let placed = dir.path().join("placed.bin");
    bench(&["--save-state", placed.to_str().unwrap()]);
    assert!(std::fs::read(&placed).unwrap() != a, "two warm-up steps moved nothing");
    // Without [gas]: exit 2, one line naming the field.
    let text = column(300, "mgpcg");
    let no_gas = &text[..text.find("[gas]").unwrap()];
    std::fs::write(&case, no_gas).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_spoutlab")).args(["bench", case.to_str().unwrap(), "--coupled", "--steps", "1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(": gas: "), "{err}");
}
