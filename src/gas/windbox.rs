//! The windbox (`docs/scenes.md`, Windbox): a plenum of uniform gauge
//! pressure p_wb below the plate, fed with a constant mass flow m_feed, its
//! gas an ideal gas of volume V (stored mass m = V M (p_out + p_wb) / (R T)).
//! Every open plate face f passes the orifice flow
//!
//!   m_f = phi_f C_d A sign(p_wb - p_c) sqrt(2 rho_up |p_wb - p_c|)       (W1)
//!
//! into (or out of) the cell c above it (rho_up the windbox density for
//! inflow, the cell's for backflow), and p_wb follows from the windbox mass
//! balance, implicit in p_wb with the bed pressures of the last step:
//!
//!   (V M / (R T)) (p_wb' - p_wb) / dt = m_feed - sum_f m_f(p_wb')        (W2)
//!
//! solved by bisection (the right side falls monotonically with p_wb'). The
//! flow of an opening follows (W1) with a response time tau (the inertia of
//! the gas in the holes; without it the bed pressure above a face, which
//! answers its inflow within the same step, and the lagged (W1) oscillate):
//!
//!   m_f' = m_f + min(1, dt / tau) (m_f(W1; p_wb') - m_f)                (W3)
//!
//! The faces then get the superficial velocity u_f = m_f / (rho_c A), which is
//! the mass the gas step takes in, so windbox plus bed conserve the gas.
//! Spouts and background thus share the feed through p_wb and interact.

use crate::config::gas::{GasCase, OpenFraction, OpenFractionRule, PlateSection};
use crate::error::InputError;
use crate::gas::solver::GasSystem;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The windbox in report.json (gas.windbox).
#[derive(Debug, Clone, Default, Serialize)]
pub struct WindboxReport {
    /// Gauge pressure at the end, Pa.
    pub pressure_pa: f64,
    /// Gas fed, kg.
    pub fed_kg: f64,
    /// Share of the gas passed through each opening (background, inlets).
    pub fraction: std::collections::BTreeMap<String, f64>,
    /// Gas passed through each opening, kg.
    pub through_kg: std::collections::BTreeMap<String, f64>,
}

/// One open plate face.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlateFace {
    /// z-face index and the cell above it.
    pub face: usize,
    pub cell: usize,
    /// phi C_d A, m^2.
    pub k_m2: f64,
    /// Opening it belongs to (index into [`Windbox::openings`]).
    pub opening: usize,
    /// Mass flow of the last step, kg/s.
    pub flow_kg_s: f64,
}

/// The windbox state and its running totals.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Windbox {
    /// Opening names: "background", then the inlets' names.
    pub openings: Vec<String>,
    pub faces: Vec<PlateFace>,
    /// V M / (R T), kg/Pa.
    pub capacity_kg_pa: f64,
    /// Absolute outlet pressure, Pa, and M / (R T), kg/(m^3 Pa).
    pub p_out: f64,
    pub rho_per_pa: f64,
    /// Gauge pressure, Pa.
    pub p_gauge: f64,
    /// Feed, kg/s.
    pub feed_kg_s: f64,
    /// Response time of the opening flows, s.
    pub response_s: f64,
    /// Gas mass fed and passed through each opening since the start, kg.
    pub fed_kg: f64,
    pub through_kg: Vec<f64>,
    /// Stored mass at the start, kg.
    pub mass0_kg: f64,
}

fn in_section(x: f64, y: f64, s: &PlateSection) -> bool {
    x >= s.min_m[0] && x < s.max_m[0] && y >= s.min_m[1] && y < s.max_m[1]
}

/// The background open fraction phi of `[gas.windbox]`: the value given
/// (in [0, 1]), or for `"design"` phi = phi_k u_bg / u_k, equal orifice
/// drops rho/2 (u / (phi C_d))^2 at the design velocities, with one
/// u_k / phi_k shared by every inlet (within 1e-9 relative).
pub fn background_open_fraction(g: &GasCase, given: OpenFraction) -> Result<f64, String> {
    let phi = match given {
        OpenFraction::Value(v) => v,
        OpenFraction::Rule(OpenFractionRule::Design) => {
            let Some(first) = g.inlet.first() else { return Err("\"design\" needs at least one gas.inlet".into()) };
            let ratio = first.velocity_m_s / first.open_fraction;
            if !(ratio.is_finite() && ratio > 0.0) {
                return Err(format!("\"design\" needs inlets with a positive velocity (a closed spout is a blocked section), got {} m/s", first.velocity_m_s));
            }
            if let Some((i, s)) = g.inlet.iter().enumerate().find(|(_, s)| ((s.velocity_m_s / s.open_fraction) / ratio - 1.0).abs() > 1e-9) {
                return Err(format!(
                    "\"design\" needs one velocity / open fraction for every inlet: gas.inlet[0] has {ratio} m/s, gas.inlet[{i}] {} m/s",
                    s.velocity_m_s / s.open_fraction
                ));
            }
            g.background_velocity_m_s / ratio
        }
    };
    if !(0.0..=1.0).contains(&phi) {
        return Err(format!("must lie in [0, 1], got {phi}"));
    }
    Ok(phi)
}

impl Windbox {
    /// Build the windbox of `[gas.windbox]` under the plate of `gas`.
    pub fn build(path: &Path, g: &GasCase, gas: &GasSystem) -> Result<Option<Self>, InputError> {
        let Some(w) = &g.windbox else { return Ok(None) };
        let bad = |f: &str, m: String| InputError::new(path, format!("gas.windbox.{f}"), m);
        if !(w.height_m.is_finite() && w.height_m > 0.0) {
            return Err(bad("height_m", format!("must be positive, got {}", w.height_m)));
        }
        if !(w.discharge_coefficient > 0.0 && w.discharge_coefficient <= 1.0) {
            return Err(bad("discharge_coefficient", format!("must lie in (0, 1], got {}", w.discharge_coefficient)));
        }
        if !(w.response_time_s.is_finite() && w.response_time_s >= 0.0) {
            return Err(bad("response_time_s", format!("must be >= 0, got {}", w.response_time_s)));
        }
        for (i, s) in g.inlet.iter().enumerate() {
            if !(s.open_fraction > 0.0 && s.open_fraction <= 1.0) {
                return Err(InputError::new(path, format!("gas.inlet[{i}].open_fraction"), format!("must lie in (0, 1], got {}", s.open_fraction)));
            }
        }
        let background_phi = background_open_fraction(g, w.background_open_fraction).map_err(|m| bad("background_open_fraction", m))?;
        let grid = &gas.grid;
        let area = grid.area(2);
        let mut openings = vec!["background".to_string()];
        openings.extend(g.inlet.iter().enumerate().map(|(i, s)| if s.name.is_empty() { format!("inlet_{i}") } else { s.name.clone() }));
        let mut faces = Vec::new();
        let mut design = 0.0;
        for j in 0..grid.n[1] {
            for i in 0..grid.n[0] {
                let cell = grid.cell(i, j, 0);
                if grid.blocked[cell] {
                    continue;
                }
                let face = grid.face(2, i, j, 0);
                design += grid.inflow[2][face] * area;
                let x = grid.lo[0] + (i as f64 + 0.5) * grid.h[0];
                let y = grid.lo[1] + (j as f64 + 0.5) * grid.h[1];
                if w.blocked.iter().any(|s| in_section(x, y, s)) {
                    continue;
                }
                let (opening, phi) = match g.inlet.iter().position(|s| x >= s.min_m[0] && x < s.max_m[0] && y >= s.min_m[1] && y < s.max_m[1]) {
                    Some(k) => (k + 1, g.inlet[k].open_fraction),
                    None => (0, background_phi),
                };
                if phi > 0.0 {
                    faces.push(PlateFace { face, cell, k_m2: phi * w.discharge_coefficient * area, opening, flow_kg_s: 0.0 });
                }
            }
        }
        if faces.is_empty() {
            return Err(bad("blocked", "no open plate face is left: the windbox cannot feed the bed".into()));
        }
        let rho_per_pa = g.molar_mass_kg_mol / (crate::gas::R_GAS * g.temperature_k);
        let feed_m3_s = w.feed_m3_s.unwrap_or(design);
        if !(feed_m3_s.is_finite() && feed_m3_s > 0.0) {
            return Err(bad("feed_m3_s", format!("must be positive, got {feed_m3_s} (the plate's velocities give no flow)")));
        }
        let open_area = (0..grid.n[0] * grid.n[1]).filter(|&c| !grid.blocked[c]).count() as f64 * area;
        let mut wb = Windbox {
            openings,
            faces,
            capacity_kg_pa: open_area * w.height_m * rho_per_pa,
            p_out: g.outlet_pressure_pa,
            rho_per_pa,
            p_gauge: 0.0,
            feed_kg_s: feed_m3_s * g.outlet_pressure_pa * rho_per_pa,
            response_s: w.response_time_s,
            fed_kg: 0.0,
            through_kg: vec![0.0; 0],
            mass0_kg: 0.0,
        };
        wb.through_kg = vec![0.0; wb.openings.len()];
        // Start in the steady state of the initial bed: sum m_f = m_feed.
        wb.p_gauge = wb.solve(gas, 0.0, f64::INFINITY);
        let p0 = wb.p_gauge;
        for k in 0..wb.faces.len() {
            wb.faces[k].flow_kg_s = wb.orifice_flow(gas, &wb.faces[k], p0);
        }
        wb.mass0_kg = wb.stored_mass();
        Ok(Some(wb))
    }

    /// Stored gas mass, kg.
    pub fn stored_mass(&self) -> f64 {
        self.capacity_kg_pa * (self.p_out + self.p_gauge)
    }

    /// Relaxation factor of the opening flows over a step `dt` (1 = none,
    /// the steady state).
    fn omega(&self, dt: f64) -> f64 {
        if dt.is_finite() && self.response_s > 0.0 {
            (dt / self.response_s).min(1.0)
        } else {
            1.0
        }
    }

    /// Mass flow through face `f` after a step `dt` at windbox gauge
    /// pressure `p`, kg/s (W3).
    fn face_flow(&self, gas: &GasSystem, f: &PlateFace, p: f64, dt: f64) -> f64 {
        let w = self.omega(dt);
        f.flow_kg_s + w * (self.orifice_flow(gas, f, p) - f.flow_kg_s)
    }

    /// Orifice flow through face `f` at windbox gauge pressure `p`, kg/s (W1).
    fn orifice_flow(&self, gas: &GasSystem, f: &PlateFace, p: f64) -> f64 {
        let dp = p - gas.p[f.cell];
        let rho_up = if dp >= 0.0 { self.rho_per_pa * (self.p_out + p) } else { gas.rho[f.cell] };
        dp.signum() * f.k_m2 * (2.0 * rho_up * dp.abs()).sqrt()
    }

    fn outflow(&self, gas: &GasSystem, p: f64, dt: f64) -> f64 {
        self.faces.iter().map(|f| self.face_flow(gas, f, p, dt)).sum()
    }

    /// p_wb' of (W2) for a step `dt` (s) from `p_prev` (dt = infinity: the
    /// steady state), by bisection to round-off.
    fn solve(&self, gas: &GasSystem, p_prev: f64, dt: f64) -> f64 {
        let c_dt = if dt.is_finite() { self.capacity_kg_pa / dt } else { 0.0 };
        let resid = |p: f64| c_dt * (p - p_prev) - self.feed_kg_s + self.outflow(gas, p, dt);
        let p_min = self.faces.iter().map(|f| gas.p[f.cell]).fold(f64::INFINITY, f64::min);
        let mut a = p_min.min(p_prev) - 1.0;
        let mut b = a + 1.0;
        while resid(b) < 0.0 {
            b = a + 2.0 * (b - a);
        }
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if resid(m) < 0.0 {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }

    /// Advance the windbox by one flow step `dt` (s) with the bed pressures
    /// of `gas` and set the plate faces' superficial velocities; the stored
    /// mass changes by exactly (m_feed - sum m_f) dt.
    pub fn step(&mut self, gas: &mut GasSystem, dt: f64) {
        let p_new = self.solve(gas, self.p_gauge, dt);
        let area = gas.grid.area(2);
        let mut total = 0.0;
        for k in 0..self.faces.len() {
            let m = self.face_flow(gas, &self.faces[k], p_new, dt);
            let f = &mut self.faces[k];
            f.flow_kg_s = m;
            self.through_kg[f.opening] += m * dt;
            total += m;
            gas.grid.inflow[2][f.face] = m / (gas.rho[f.cell] * area);
        }
        // The stored mass follows the flows actually passed (round-off of the
        // bisection goes into p_wb, not into the balance).
        let stored = self.stored_mass() + (self.feed_kg_s - total) * dt;
        self.p_gauge = stored / self.capacity_kg_pa - self.p_out;
        self.fed_kg += self.feed_kg_s * dt;
    }

    /// The report.json summary.
    pub fn report(&self) -> WindboxReport {
        let split = self.split();
        WindboxReport {
            pressure_pa: self.p_gauge,
            fed_kg: self.fed_kg,
            fraction: self.openings.iter().cloned().zip(split).collect(),
            through_kg: self.openings.iter().cloned().zip(self.through_kg.iter().copied()).collect(),
        }
    }

    /// Fraction of the gas passed so far through each opening.
    pub fn split(&self) -> Vec<f64> {
        let t: f64 = self.through_kg.iter().sum();
        self.through_kg.iter().map(|m| if t != 0.0 { m / t } else { 0.0 }).collect()
    }
}
