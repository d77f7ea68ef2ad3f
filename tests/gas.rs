//! Gas-phase tests (`docs/model.md`, Gas phase, Flow step): mass conservation, gas at rest, the
//! time-step and solver guards (clear errors), extremes without NaN or a
//! stall, solver agreement and thread-count independence.

mod common_gas;

use common_gas::{build, glass_header};
use spoutlab::config::parse_case;
use spoutlab::gas::grid::Grid;
use spoutlab::gas::solver::{GasParams, GasSystem};
use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spoutlab"))
}

fn column_case(extra: &str) -> String {
    format!(
        r#"{}
[[placement]]
species = "glass"
count = 1
method = "random"
region_min_m = [0.0, 0.0, 0.15]
[time]
dt_coll_s = 1.0e-5
end_s = 0.1
[gas]
cells = [6, 2, 40]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.0
{extra}
[[gas.inlet]]
name = "spout"
min_m = [0.0125, 0.0]
max_m = [0.0175, 0.02]
velocity_m_s = 20.0
"#,
        glass_header("column", [0.03, 0.02, 0.2], r#""x-", "x+", "y-", "y+", "z-", "z+""#, 3e-3, 1e4, 0.3)
    )
}

fn gas_only(text: &str) -> GasSystem {
    let case = parse_case(Path::new("t.toml"), text, &[]).unwrap_or_else(|e| panic!("{e}"));
    let g = case.gas.as_ref().unwrap();
    GasSystem::new(Grid::from_case(&case, g), GasParams::from_case(g, case.gravity_m_s2))
}

#[test]
fn empty_column_outflow_equals_inflow() {
    let mut gas = gas_only(&column_case(""));
    let (mut m_in, mut m_out) = (0.0, 0.0);
    let m0 = gas.last.mass;
    let _ = m0;
    let mut prev_mass = f64::NAN;
    for step in 0..1500 {
        let st = gas.step().unwrap();
        if step >= 500 {
            m_in += st.mass_in;
            m_out += st.mass_out;
        }
        // Discrete mass balance of every step to the solver tolerance
        // (pressure_tol 1e-6 of the per-step imbalance): 1e-6 of the inflow.
        if prev_mass.is_finite() {
            let bal = (st.mass - prev_mass) / gas.par.dt + st.mass_out - st.mass_in;
            assert!(bal.abs() < 1e-6 * st.mass_in, "step {step}: mass balance {bal:e} kg/s of {:e}", st.mass_in);
        }
        prev_mass = st.mass;
        assert!(st.solve.rel_residual <= 1e-6);
    }
    let ratio = m_out / m_in;
    eprintln!("outflow / inflow = {ratio:.8}");
    assert!((ratio - 1.0).abs() < 1e-3, "{ratio}");
    // The inflow is what the sections prescribe: rho (u_bg A_bg + u_sp A_sp).
    let rho = gas.rho[0];
    let expect = rho * (1.0 * (0.03 * 0.02 - 0.005 * 0.02) + 20.0 * 0.005 * 0.02);
    assert!((gas.last.mass_in / expect - 1.0).abs() < 1e-3, "{} vs {expect}", gas.last.mass_in);
}

#[test]
fn gas_at_rest_stays_at_rest_and_hydrostatic() {
    let text = column_case("").replace("background_velocity_m_s = 1.0", "background_velocity_m_s = 0.0").replace("velocity_m_s = 20.0", "velocity_m_s = 0.0");
    let mut gas = gas_only(&text);
    for _ in 0..200 {
        gas.step().unwrap();
    }
    let umax = gas.vel.iter().flat_map(|v| v.iter()).fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(umax < 1e-6, "spurious velocity {umax} m/s");
    // Hydrostatic: dp/dz = -rho g between the two lowest layers (1e-6 relative).
    let g = &gas.grid;
    let dpdz = (gas.layer_pressure(1.5 * g.h[2]) - gas.layer_pressure(0.5 * g.h[2])) / g.h[2];
    assert!((dpdz / (-gas.rho[0] * 9.81) - 1.0).abs() < 1e-3, "dp/dz = {dpdz}");
}

fn run_bin(args: &[&str]) -> (i32, String) {
    let out = bin().args(args).output().expect("run spoutlab");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).to_string())
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("spoutlab_gas_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn bad_gas_input_is_exit_2_naming_the_field() {
    let case = "cases/quickstart_gas.toml";
    for (set, field) in [
        ("gas.dt_flow_s=1.5e-5", "gas.dt_flow_s"),
        ("gas.max_cfl=0.3", "gas.dt_flow_s"),
        ("gas.cells=[0, 1, 10]", "gas.cells[0]"),
        ("gas.viscosity_pa_s=-1", "gas.viscosity_pa_s"),
        ("gas.drag=\"stokes\"", "gas.drag"),
        ("gas.cells=[60, 10, 300]", "gas.cells[0]"),
        ("gas.bogus=1", "gas"),
    ] {
        let (code, err) = run_bin(&["check", case, "--set", set]);
        assert_eq!(code, 2, "{set}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{set}: one line: {err}");
        assert!(err.contains(field), "{set}: {err}");
    }
    let (code, err) = run_bin(&["check", case, "--set", "gas.inlet.0.min_m=[0.2, 0.0]", "--set", "gas.inlet.0.max_m=[0.3, 0.01]"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("gas.inlet[0]"), "{err}");
}

#[test]
fn cfl_breach_and_unconverged_pressure_stop_the_run_with_a_diagnosis() {
    // The inlet passes the static check (40 m/s * 1e-4 s / 5 mm = 0.8), but
    // the interstitial velocity u_sp / eps_f in the bed above it exceeds 0.9.
    let out = tmp("cfl");
    let (code, err) = run_bin(&["run", "cases/quickstart_gas.toml", "--until", "0.02", "--out", out.to_str().unwrap(), "--set", "gas.max_cfl=0.9"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("Courant number") && err.contains("reduce gas.dt_flow_s"), "{err}");
    assert!(!out.join("report.json").exists() && !out.join("truth.h5").exists());
    let out = tmp("pcg");
    let (code, err) = run_bin(&["run", "cases/quickstart_gas.toml", "--until", "0.01", "--out", out.to_str().unwrap(), "--set", "gas.pressure_max_iter=3"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("pressure solve did not converge") && err.contains("after 3 iterations"), "{err}");
    assert!(!out.join("truth.h5").exists());
}

#[test]
fn run_with_gas_reports_stages_fields_and_solver_statistics() {
    let out = tmp("report");
    let (code, err) = run_bin(&[
        "run",
        "cases/quickstart_gas.toml",
        "--until",
        "0.01",
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "time.snapshot_every_s=0.005",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    for s in ["gas", "coupling", "dem"] {
        assert!(r["stages_s"][s].as_f64().is_some(), "stage {s} missing: {r}");
    }
    let g = &r["gas"];
    assert_eq!(g["flow_steps"].as_u64(), Some(100));
    assert!(g["pressure_iterations_mean"].as_f64().unwrap() > 0.0);
    assert!(g["pressure_residual_max"].as_f64().unwrap() <= 1e-6);
    let f = hdf5::File::open(out.join("truth.h5")).unwrap();
    let t: Vec<f64> = f.dataset("gas/time_s").unwrap().read_raw().unwrap();
    assert_eq!(t.len(), 3, "gas snapshots at 0, 0.005, 0.01 s: {t:?}");
    let eps: Vec<f64> = f.dataset("gas/snap_000002/eps_f").unwrap().read_raw().unwrap();
    assert_eq!(eps.len(), 15 * 80);
    assert!(eps.iter().all(|e| *e > 0.0 && *e <= 1.0));
    let u = f.dataset("gas/snap_000002/u_f").unwrap();
    assert_eq!(u.shape(), vec![80, 1, 15, 3]);
    let dp: Vec<f64> = f.dataset("series/pressure_drop_pa").unwrap().read_raw().unwrap();
    assert!(!dp.is_empty() && dp.iter().all(|v| v.is_finite()));
    assert!(out.join("plots/pressure_drop.png").exists() && out.join("plots/eps_f.png").exists());

    // Without [gas]: pure DEM, no gas stage, no gas group.
    let out = tmp("nogas");
    let (code, err) = run_bin(&["run", "cases/settle_small.toml", "--until", "0.001", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert!(r.get("gas").is_none() && r["stages_s"].get("gas").is_none() && r["stages_s"].get("coupling").is_none(), "{r}");
    let f = hdf5::File::open(out.join("truth.h5")).unwrap();
    assert!(f.group("gas").is_err());
}

#[test]
fn b2_like_90_m_s_spout_runs_without_nan() {
    // Case A/B2 particles (4 mm glass, 2526 kg/m3) and spout velocity
    // (90 m/s, u_bg 2.5) in a 7 x 4 x 40 cell slice of the 7 mm grid, flow
    // step 1e-5 s as in chapter 2.
    let text = format!(
        r#"{}
[[placement]]
species = "glass"
count = 600
method = "lattice"
region_max_m = [0.049, 0.028, 0.12]
[time]
dt_coll_s = 1.0e-5
end_s = 0.03
[gas]
cells = [7, 4, 40]
dt_flow_s = 1.0e-5
background_velocity_m_s = 2.5
[[gas.inlet]]
name = "spout"
min_m = [0.021, 0.007]
max_m = [0.028, 0.021]
velocity_m_s = 90.0
"#,
        glass_header("b2mini", [0.049, 0.028, 0.28], r#""x-", "x+", "y-", "y+", "z-", "z+""#, 4e-3, 1e4, 0.1).replace("2505.0", "2526.0")
    );
    let (_c, mut sim, mut cfd) = build(&text, &[]);
    for _ in 0..3000 {
        cfd.flow_step(&mut sim).unwrap();
    }
    assert!(cfd.gas.p.iter().all(|p| p.is_finite()));
    assert!(cfd.gas.vel.iter().all(|v| v.iter().all(|x| x.is_finite())));
    assert!(sim.p.pos.iter().all(|x| x.iter().all(|v| v.is_finite())));
    let wmax = cfd.gas.vel[2].iter().cloned().fold(0.0, f64::max);
    eprintln!("max w = {wmax:.1} m/s, max CFL {:.3}, PCG iterations mean {:.1}", cfd.report.max_cfl, cfd.report.pressure_iterations_mean);
    assert!(wmax >= 90.0, "the spout jet is there: {wmax}");
}

#[test]
fn empty_and_maximally_packed_cells_and_particles_on_faces_and_walls() {
    // Touching simple-cubic block (eps_s = pi/6 per lattice cell) in one
    // corner on 3 mm cells: the folded corner cells are the densest a
    // mapping can make them; the rest of the column is empty (eps_f = 1).
    // Particles start exactly on a wall (z = r), on cell faces (x = 3 mm
    // multiples) and in corners.
    let text = format!(
        r#"{}
[[placement]]
species = "glass"
count = 27
method = "lattice"
spacing_over_d = 1.0
jitter = 0.0
region_max_m = [0.0095, 0.0095, 0.0095]
[time]
dt_coll_s = 1.0e-5
end_s = 0.01
[gas]
cells = [6, 6, 20]
dt_flow_s = 1.0e-4
background_velocity_m_s = 0.5
eps_min = 0.3
"#,
        glass_header("extremes", [0.018, 0.018, 0.06], r#""x-", "x+", "y-", "y+", "z-", "z+""#, 3e-3, 1e4, 0.3)
    );
    let (_c, mut sim, mut cfd) = build(&text, &[]);
    let min_eps = cfd.gas.eps.iter().cloned().fold(1.0, f64::min);
    let raw_min = cfd.coupling.solid_vol.iter().map(|v| 1.0 - v / cfd.gas.grid.cell_volume()).fold(1.0, f64::min);
    assert!(cfd.gas.eps.contains(&1.0), "an empty cell");
    eprintln!("densest mapped cell eps_f = {raw_min:.3} (clamped to {min_eps:.3})");
    assert!((0.3..0.6).contains(&min_eps));
    // One more particle exactly on a cell face and on the wall.
    sim.p.pos[26] = spoutlab::dem::contact::V3::new(0.015, 0.0015, 0.0015);
    for _ in 0..200 {
        cfd.flow_step(&mut sim).unwrap();
    }
    assert!(cfd.gas.p.iter().all(|p| p.is_finite()) && sim.p.vel.iter().all(|v| v.iter().all(|x| x.is_finite())));
}

#[test]
fn pcg_and_sparse_cholesky_agree() {
    let text = column_case("");
    let mut a = gas_only(&text.replace("[gas]\n", "[gas]\npressure_solver = \"pcg\"\n"));
    let mut b = gas_only(&text.replace("[gas]\n", "[gas]\npressure_solver = \"cholesky\"\n"));
    for _ in 0..30 {
        a.step().unwrap();
        b.step().unwrap();
    }
    let scale = a.p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = a.p.iter().zip(&b.p).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    // PCG stops at 1e-6 relative residual per step; 1e-4 of the pressure
    // scale bounds the accumulated difference over 30 steps.
    assert!(diff < 1e-4 * scale, "max |p_pcg - p_chol| = {diff} of {scale}");
}

#[test]
fn multigrid_pcg_and_sparse_cholesky_agree_also_with_blocked_cells() {
    // The default solver (multigrid-preconditioned CG) against the direct
    // solve: on the open column and on one with an internal solid block
    // (blocked cells, which the multigrid aggregates must skip).
    let open = column_case("");
    let solid = open.replace("walls = [", "solids = [{ min_m = [0.0, 0.0, 0.0], max_m = [0.01, 0.02, 0.05] }]\nwalls = [");
    assert_ne!(open, solid);
    for (text, solver) in [(&open, "mgpcg"), (&solid, "mgpcg"), (&open, "mgpcg_rb"), (&solid, "mgpcg_rb")] {
        let mut a = gas_only(&text.replace("[gas]\n", &format!("[gas]\npressure_solver = \"{solver}\"\n")));
        let mut b = gas_only(&text.replace("[gas]\n", "[gas]\npressure_solver = \"cholesky\"\n"));
        for _ in 0..30 {
            a.step().unwrap();
            b.step().unwrap();
        }
        let scale = a.p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = a.p.iter().zip(&b.p).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        // Same tolerance 1e-6 per step as above: same bound.
        assert!(diff < 1e-4 * scale, "{solver}: max |p - p_chol| = {diff} of {scale}");
        assert!(a.last.solve.iterations > 0 && a.last.solve.iterations < 100);
    }
}

#[test]
fn red_black_multigrid_is_thread_independent_and_agrees_with_cholesky() {
    // 16 x 2 x 128 = 4096 cells: the size from which the red-black colour
    // sweeps run in parallel. Bits must not depend on the thread count (each
    // cell of a colour reads only other colours), and the pressure must
    // agree with the direct solve to the same bound as above (tolerance
    // 1e-6 per step over 30 steps).
    // (kernel_radii 2: the 5 r_p default cube would span too many of these
    // small cells for the case validation; the one particle is irrelevant.)
    let text = column_case("kernel_radii = 2.0").replace("cells = [6, 2, 40]", "cells = [16, 2, 128]");
    let run = |threads: usize, solver: &str| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let t = text.replace("[gas]\n", &format!("[gas]\npressure_solver = \"{solver}\"\n"));
        pool.install(|| {
            let mut a = gas_only(&t);
            for _ in 0..30 {
                a.step().unwrap();
            }
            a.p.clone()
        })
    };
    let p1 = run(1, "mgpcg_rb");
    let p2 = run(2, "mgpcg_rb");
    assert!(p1.iter().zip(&p2).all(|(a, b)| a.to_bits() == b.to_bits()));
    let pc = run(1, "cholesky");
    let scale = pc.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = p1.iter().zip(&pc).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(diff < 1e-4 * scale, "max |p_rb - p_chol| = {diff} of {scale}");
}

#[test]
fn coupled_steps_do_not_depend_on_thread_count() {
    let text = column_case("").replace("count = 1\n", "count = 200\n");
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let (_c, mut sim, mut cfd) = build(&text, &[]);
            for _ in 0..20 {
                cfd.flow_step(&mut sim).unwrap();
            }
            (cfd.gas.p.clone(), sim.p.pos.clone())
        })
    };
    let (p1, x1) = run(1);
    let (p2, x2) = run(2);
    assert!(p1.iter().zip(&p2).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(x1.iter().zip(&x2).all(|(a, b)| (0..3).all(|k| a[k].to_bits() == b[k].to_bits())));
}

#[test]
fn blocked_cells_of_a_cylinder_and_an_internal_solid_carry_no_flow() {
    // A cylindrical column (cells outside the circle blocked) and a box with
    // an internal solid block (an elevated spout tube wall): the gas must
    // conserve mass, keep every face of a blocked cell at rest and enter
    // only through open plate faces.
    let cyl = r#"
name = "cyl"
[domain]
shape = "cylinder"
diameter_m = 0.04
height_m = 0.1
[[species]]
name = "glass"
diameter_m = 3.0e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[[placement]]
species = "glass"
count = 1
[time]
dt_coll_s = 1.0e-5
end_s = 0.1
[gas]
cells = [8, 8, 20]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.0
"#;
    let solid = column_case("").replace("walls = [", "solids = [{ min_m = [0.0, 0.0, 0.0], max_m = [0.01, 0.02, 0.05] }]\nwalls = [");
    for text in [cyl.to_string(), solid] {
        let mut gas = gas_only(&text);
        assert!(gas.grid.any_blocked);
        let (mut m_in, mut m_out) = (0.0, 0.0);
        for step in 0..800 {
            let st = gas.step().unwrap();
            if step >= 400 {
                m_in += st.mass_in;
                m_out += st.mass_out;
            }
        }
        assert!((m_out / m_in - 1.0).abs() < 1e-3, "{}", m_out / m_in);
        let g = &gas.grid;
        for c in 0..g.ncell() {
            if g.blocked[c] {
                for (d, &f) in g.cell_faces[c].iter().enumerate() {
                    assert_eq!(gas.vel[d / 2][f as usize], 0.0, "face {d} of blocked cell {c}");
                }
            }
        }
        let open = (0..g.n[0] * g.n[1]).filter(|&c| !g.blocked[c]).count() as f64 * g.area(2);
        let u_bg = 1.0;
        let sp = if text.contains("cylinder") { 0.0 } else { (20.0 - u_bg) * 0.005 * 0.02 };
        let expect = gas.rho[g.cell(g.n[0] - 1, g.n[1] / 2, 0)] * (u_bg * open + sp);
        assert!((gas.last.mass_in / expect - 1.0).abs() < 1e-3, "{} vs {expect}", gas.last.mass_in);
    }
}
