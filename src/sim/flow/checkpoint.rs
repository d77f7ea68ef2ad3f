//! The gas stage's checkpoint section (`docs/architecture.md`,
//! Checkpoints): the gas system ([`crate::gas::GasSystem`]'s part), the
//! coupling's mapped solids and porosity at the particles, the windbox
//! (pressure, flows, totals), the running gas statistics and the
//! pressure-drop series. Wall and CPU times are not saved (a resumed run
//! times its own work).

use super::Flow;
use crate::io::checkpoint::{same_len, Checkpoint, Decoder, Encoder};

impl Checkpoint for Flow {
    fn section(&self) -> String {
        "flow".into()
    }

    fn save(&self, out: &mut Encoder) {
        self.gas.save(out);
        out.f64s(&self.coupling.solid_vol);
        out.f64s(&self.coupling.eps_at_particle);
        out.f64s(&self.dp_t);
        out.f64s(&self.dp);
        out.u64(self.iter_sum);
        out.f64(self.resid_sum);
        out.f64(self.mass0);
        let r = &self.report;
        for v in [r.flow_steps, r.pressure_iterations_max as u64, r.momentum_sweeps_max as u64] {
            out.u64(v);
        }
        for v in [
            r.pressure_iterations_mean,
            r.pressure_residual_max,
            r.pressure_residual_mean,
            r.max_cfl,
            r.mass_in_kg,
            r.mass_out_kg,
            r.mass_stored_change_kg,
            r.mass_balance_error,
        ] {
            out.f64(v);
        }
        out.bool(self.windbox.is_some());
        if let Some(w) = &self.windbox {
            out.f64(w.p_gauge);
            out.f64(w.fed_kg);
            out.f64(w.mass0_kg);
            out.f64s(&w.through_kg);
            out.f64s(&w.faces.iter().map(|f| f.flow_kg_s).collect::<Vec<_>>());
        }
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        self.gas.restore(d)?;
        self.coupling.solid_vol = d.f64s()?;
        self.coupling.eps_at_particle = d.f64s()?;
        self.dp_t = d.f64s()?;
        self.dp = d.f64s()?;
        self.iter_sum = d.u64()?;
        self.resid_sum = d.f64()?;
        self.mass0 = d.f64()?;
        let r = &mut self.report;
        r.flow_steps = d.u64()?;
        r.pressure_iterations_max = d.u64()? as usize;
        r.momentum_sweeps_max = d.u64()? as usize;
        for v in [
            &mut r.pressure_iterations_mean,
            &mut r.pressure_residual_max,
            &mut r.pressure_residual_mean,
            &mut r.max_cfl,
            &mut r.mass_in_kg,
            &mut r.mass_out_kg,
            &mut r.mass_stored_change_kg,
            &mut r.mass_balance_error,
        ] {
            *v = d.f64()?;
        }
        if d.bool()? != self.windbox.is_some() {
            return Err("windbox saved for a scene without one, or missing".into());
        }
        if let Some(w) = self.windbox.as_mut() {
            w.p_gauge = d.f64()?;
            w.fed_kg = d.f64()?;
            w.mass0_kg = d.f64()?;
            w.through_kg = same_len(d.f64s()?, w.through_kg.len(), "windbox openings")?;
            let flows = same_len(d.f64s()?, w.faces.len(), "windbox faces")?;
            for (f, m) in w.faces.iter_mut().zip(flows) {
                f.flow_kg_s = m;
            }
        }
        Ok(())
    }
}
