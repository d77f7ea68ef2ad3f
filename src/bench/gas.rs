//! `spoutlab bench CASE --gas-solvers`: the flow step of the gas phase alone
//! (no particles) on a case's grid, per pressure solver and thread count,
//! with each phase's cost per cell-step.

use crate::config::load_case;
use crate::runtime::clock::process_cpu_s as cpu_time_s;
use anyhow::Result;
use std::path::Path;
use std::time::Instant;

/// The solvers timed: the one named by `--set gas.pressure_solver=...`, or all.
fn solvers_of(set: &[String]) -> Vec<String> {
    let named = set.iter().rev().find_map(|s| s.strip_prefix("gas.pressure_solver=").map(|v| v.trim_matches('"').to_string()));
    match named {
        Some(s) => vec![s],
        None => ["pcg", "mgpcg", "mgpcg_rb", "cholesky"].map(String::from).to_vec(),
    }
}

/// Time `steps` flow steps of the gas phase alone after 20 warm-up steps,
/// for each solver and each thread count; prints wall and CPU per step,
/// wall ns per cell-step of each phase (momentum predictor, pressure
/// assembly, solve, correction), CG iterations and momentum sweeps.
pub fn solvers(path: &Path, set: &[String], steps: u64, threads: &[usize]) -> Result<()> {
    use crate::gas::grid::Grid;
    use crate::gas::solver::{GasParams, GasSystem};
    for solver in solvers_of(set) {
        let mut ov = set.to_vec();
        ov.push(format!("gas.pressure_solver=\"{solver}\""));
        let case = load_case(path, &ov)?;
        let g = case.gas.as_ref().ok_or_else(|| anyhow::anyhow!("{}: the case has no [gas] section", path.display()))?;
        for &t in threads {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
            pool.install(|| -> Result<()> {
                let mut gas = GasSystem::new(Grid::from_case(&case, g), GasParams::from_case(g, case.gravity_m_s2));
                for _ in 0..20 {
                    gas.step()?;
                }
                let c0 = cpu_time_s();
                let t0 = Instant::now();
                let (mut its, mut sweeps, mut ph) = (0, 0, [0.0f64; 4]);
                for _ in 0..steps {
                    let st = gas.step()?;
                    its += st.solve.iterations;
                    sweeps += st.sweeps;
                    for k in 0..4 {
                        ph[k] += st.phase_s[k];
                    }
                }
                let n = steps.max(1) as f64;
                let per_cell = 1e9 / (n * gas.grid.ncell() as f64);
                println!(
                    "{solver} {t} thread(s): {:.2} ms wall, {:.2} ms CPU per flow step; {:.1} ns wall per cell-step (momentum {:.1}, assembly {:.1}, solve {:.1}, correction {:.1}); {:.1} iterations per solve, {:.1} momentum sweeps",
                    1e3 * t0.elapsed().as_secs_f64() / n,
                    1e3 * (cpu_time_s() - c0) / n,
                    t0.elapsed().as_secs_f64() * per_cell,
                    ph[0] * per_cell,
                    ph[1] * per_cell,
                    ph[2] * per_cell,
                    ph[3] * per_cell,
                    its as f64 / n,
                    sweeps as f64 / n,
                );
                Ok(())
            })?;
        }
    }
    Ok(())
}
