//! `spoutlab bench gas`: one flow step of the gas phase alone (no particles)
//! with each pressure solver on a case's grid.

use crate::config::load_case;
use crate::runtime::clock::process_cpu_s as cpu_time_s;
use anyhow::Result;
use std::path::Path;
use std::time::Instant;

/// Time one flow step of the gas phase
/// alone (no particles) with each pressure solver on the case's grid,
/// after 20 warm-up steps; prints wall and CPU ms per step and CG iterations.
pub fn solvers(path: &Path, set: &[String], steps: u64) -> Result<()> {
    use crate::gas::grid::Grid;
    use crate::gas::solver::{GasParams, GasSystem};
    for solver in ["pcg", "mgpcg", "mgpcg_rb", "cholesky"] {
        let mut ov = set.to_vec();
        ov.push(format!("gas.pressure_solver=\"{solver}\""));
        let case = load_case(path, &ov)?;
        let g = case.gas.as_ref().ok_or_else(|| anyhow::anyhow!("{}: the case has no [gas] section", path.display()))?;
        let mut gas = GasSystem::new(Grid::from_case(&case, g), GasParams::from_case(g, case.gravity_m_s2));
        for _ in 0..20 {
            gas.step()?;
        }
        let c0 = cpu_time_s();
        let t0 = Instant::now();
        let mut its = 0;
        let mut sweeps = 0;
        let mut ph = [0.0f64; 4];
        for _ in 0..steps {
            let st = gas.step()?;
            its += st.solve.iterations;
            sweeps += st.sweeps;
            for k in 0..4 {
                ph[k] += st.phase_s[k];
            }
        }
        let n = steps.max(1) as f64;
        let tot: f64 = ph.iter().sum::<f64>().max(1e-300);
        println!(
            "{solver}: {:.2} ms wall, {:.2} ms CPU per flow step (whole gas step), {:.1} iterations per solve, {:.1} momentum sweeps; wall shares: momentum {:.0}%, pressure assembly {:.0}%, solve {:.0}%, correction {:.0}%",
            1e3 * t0.elapsed().as_secs_f64() / n,
            1e3 * (cpu_time_s() - c0) / n,
            its as f64 / n,
            sweeps as f64 / n,
            100.0 * ph[0] / tot,
            100.0 * ph[1] / tot,
            100.0 * ph[2] / tot,
            100.0 * ph[3] / tot
        );
    }
    Ok(())
}
