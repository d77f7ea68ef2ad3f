//! The small box case the run-level tests share: `count` 3 mm glass beads
//! on a jittered lattice settling in a 0.03 x 0.012 x 0.06 m box with the
//! glass contact laws (e_n 0.9, mu 0.2 / 0.3, k_n 1e4), at a collision
//! step of 4.7e-6 s that divides no contact time. Tests append their own
//! sections (instruments, guards, seeds) to the text.
#![allow(dead_code)]

/// The case text: `name`, `count` beads, `end_s` and `snapshot_every_s` (s).
pub fn small_box_case(name: &str, count: usize, end_s: f64, snapshot_every_s: f64) -> String {
    format!(
        r#"name = "{name}"
[domain]
shape = "box"
size_m = [0.03, 0.012, 0.06]
[[species]]
name = "glass"
diameter_m = 3.0e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.2
k_n = 1.0e4
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = 0.3
k_n = 1.0e4
[[placement]]
species = "glass"
count = {count}
method = "lattice"
jitter = 0.2
[time]
dt_coll_s = 4.7e-6
end_s = {end_s:e}
snapshot_every_s = {snapshot_every_s:e}
"#
    )
}
