//! Shared helpers of the gas and coupling tests: build a case from TOML text
//! and its DEM and coupling stages.
#![allow(dead_code)]

use spoutlab::config::{parse_case, Case};
use spoutlab::dem::{self, DemSystem};
use spoutlab::sim::Flow;
use std::path::Path;

pub fn build(text: &str, set: &[&str]) -> (Case, DemSystem, Flow) {
    let path = Path::new("test.toml");
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let case = parse_case(path, text, &set).unwrap_or_else(|e| panic!("{e}"));
    let sim = dem::build(path, &case).unwrap_or_else(|e| panic!("{e}"));
    let cfd = Flow::build(path, &case, case.gas.as_ref().expect("[gas]"), &sim).unwrap_or_else(|e| panic!("{e}"));
    (case, sim, cfd)
}

/// Glass beads of diameter d (m) with soft contacts, dt_coll given.
pub fn glass_header(name: &str, size: [f64; 3], walls: &str, d: f64, k_n: f64, mu_pw: f64) -> String {
    format!(
        r#"
name = "{name}"
[domain]
shape = "box"
size_m = [{}, {}, {}]
walls = [{walls}]
[[species]]
name = "glass"
diameter_m = {d:e}
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = {k_n:e}
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = {mu_pw}
k_n = {k_n:e}
"#,
        size[0], size[1], size[2]
    )
}

/// Gauge pressure at the bottom plate, Pa (the library's momentum-consistent
/// extrapolation from the two lowest layers).
pub fn plate_pressure(cfd: &Flow) -> f64 {
    cfd.gas.plate_pressure()
}
