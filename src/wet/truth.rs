//! The wet stage in `truth.h5` (`docs/interface.md`, truth.h5, wet runs):
//! group `/wet` with the model switches as attributes and the wet time
//! series; the particles' moisture contents go with each particle snapshot
//! (`/particles/snap_NNNNNN/moisture`, written by the recorder).

use super::Wet;
use crate::io::truth::{set_str_attr, write_f64};
use anyhow::Result;

impl Wet {
    /// Every particle's moisture content X_w [4.16], kg/kg, in particle order.
    pub fn x_w_all(&self) -> Vec<f64> {
        (0..self.moisture.len()).map(|i| self.moisture.x_w(i)).collect()
    }
}

/// Write `/wet` into the truth file.
pub fn write(w: &Wet, file: &hdf5::File) -> Result<()> {
    let g = file.create_group("wet")?;
    set_str_attr(&g, "restitution", &format!("{:?}", w.par.model).to_lowercase())?;
    for (name, on) in [("mass_change", w.par.mass_change), ("volume_growth", w.par.volume_growth), ("evaporation", w.par.evaporation)] {
        set_str_attr(&g, name, if on { "true" } else { "false" })?;
    }
    let s = &w.series;
    let n = s.t_s.len();
    for (name, data, units) in [
        ("time_s", &s.t_s, "s"),
        ("mean_e_n", &s.mean_e_n, "1"),
        ("mean_x_w", &s.mean_x_w, "kg/kg"),
        ("sd_x_w", &s.sd_x_w, "kg/kg"),
        ("max_x_w", &s.max_x_w, "kg/kg"),
        ("mean_temperature", &s.mean_t_k, "K"),
        ("droplets_in_flight", &s.droplets, "1"),
        ("bed_height", &s.bed_height_m, "m"),
    ] {
        write_f64(&g, name, &[n], data, units)?;
    }
    Ok(())
}
