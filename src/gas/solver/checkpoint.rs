//! The gas system's part of a checkpoint (`docs/architecture.md`,
//! Checkpoints): the fields (pressure, density, porosity now and at the
//! previous step, face velocities, drag sinks, cell-centre velocities), the
//! inflow the windbox sets, the solvers' warm starts (the last pressure
//! correction, the predictor increments), time and step count. The rest
//! of the struct is rebuilt by every step.

use super::GasSystem;
use crate::io::checkpoint::{Checkpoint, Decoder, Encoder};

fn save3(out: &mut Encoder, v: &[Vec<f64>; 3]) {
    v.iter().for_each(|x| out.f64s(x));
}

/// Three vectors with the lengths the rebuilt system has.
fn load3(d: &mut Decoder, like: &[Vec<f64>; 3], what: &str) -> Result<[Vec<f64>; 3], String> {
    Ok([d.f64s_of(like[0].len(), what)?, d.f64s_of(like[1].len(), what)?, d.f64s_of(like[2].len(), what)?])
}

impl Checkpoint for GasSystem {
    fn section(&self) -> String {
        "gas".into()
    }

    fn save(&self, out: &mut Encoder) {
        for v in [&self.p, &self.rho, &self.eps, &self.eps_old, &self.dp] {
            out.f64s(v);
        }
        for v in [&self.vel, &self.sink_b, &self.sink_bv, &self.pred_inc, &self.centre_vel, &self.grid.inflow] {
            save3(out, v);
        }
        out.f64(self.time);
        out.u64(self.steps);
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        let nc = self.grid.ncell();
        self.p = d.f64s_of(nc, "pressure")?;
        self.rho = d.f64s_of(nc, "density")?;
        self.eps = d.f64s_of(nc, "porosity")?;
        self.eps_old = d.f64s_of(nc, "previous porosity")?;
        self.dp = d.f64s_of(nc, "pressure correction")?;
        self.vel = load3(d, &self.vel, "face velocities")?;
        self.sink_b = load3(d, &self.sink_b, "drag sinks")?;
        self.sink_bv = load3(d, &self.sink_bv, "drag sinks")?;
        self.pred_inc = load3(d, &self.pred_inc, "predictor increments")?;
        self.centre_vel = load3(d, &self.centre_vel, "centre velocities")?;
        self.grid.inflow = load3(d, &self.grid.inflow, "inflow")?;
        self.time = d.f64()?;
        self.steps = d.u64()?;
        Ok(())
    }
}
