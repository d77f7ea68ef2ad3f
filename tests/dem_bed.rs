//! Many-particle behaviour: energy conservation of an elastic gas, beds at
//! rest, settling to a random packing, and reproducibility across threads.

mod common;
use common::law;
use spoutlab::config::case::Integrator;
use spoutlab::config::parse_case;
use spoutlab::dem::contact::V3;
use spoutlab::dem::particles::Particles;
use spoutlab::dem::probe::{elastic_gas, mass, plane, system, D, RHO};
use spoutlab::dem::DemSystem;
use std::path::Path;

fn box_walls(l: [f64; 3]) -> Vec<spoutlab::dem::walls::Wall> {
    vec![
        plane([0.0; 3], [1.0, 0.0, 0.0]),
        plane([l[0], 0.0, 0.0], [-1.0, 0.0, 0.0]),
        plane([0.0; 3], [0.0, 1.0, 0.0]),
        plane([0.0, l[1], 0.0], [0.0, -1.0, 0.0]),
        plane([0.0; 3], [0.0, 0.0, 1.0]),
        plane([0.0, 0.0, l[2]], [0.0, 0.0, -1.0]),
    ]
}

#[test]
fn elastic_frictionless_gas_conserves_energy() {
    // e_n = 1, mu = 0, no gravity: 64 spheres in a 2 cm box bounce for 1000
    // collisions per particle at 20.37 steps per contact (a step that does
    // not divide the contact time). Each collision's impulse is exact to
    // second order in the step whatever its phase, and its error is random in
    // sign, so kinetic + spring energy stays within 1e-3.
    let l = law(1.0, 1.0, 0.0, 1.0e4, false);
    for integ in [Integrator::SymplecticEuler, Integrator::VelocityVerlet] {
        let run = elastic_gas(&l, 20.37, 1000, integ).unwrap();
        assert!(run.collisions_per_particle >= 1000.0);
        assert!(
            run.energy_drift.abs() < 1e-3,
            "{integ:?}: energy drift {:.3e} after {} collisions per particle",
            run.energy_drift,
            run.collisions_per_particle
        );
    }
}

#[test]
fn particle_on_plate_and_column_stay_at_rest() {
    let l = law(0.97, 0.33, 0.3, 1.0e4, true);
    let m = mass(D);
    let g = 9.81;
    let dt = spoutlab::dem::contact::LawConst::from_law(&l).contact_time(m / 2.0) / 50.0;
    // A column of 5 spheres on the plate z = 0, each overlap at the
    // equilibrium of the weight above it: (number of spheres above + 1) m g / k.
    let k = 1.0e4;
    let mut p = Particles::default();
    let mut z = D / 2.0 - 5.0 * m * g / k;
    p.push(0, D / 2.0, RHO, V3::new(0.01, 0.01, z), V3::zeros());
    for above in (0..4).rev() {
        z += D - (above as f64 + 1.0) * m * g / k;
        p.push(0, D / 2.0, RHO, V3::new(0.01, 0.01, z), V3::zeros());
    }
    // A lone sphere resting on the plate elsewhere.
    p.push(0, D / 2.0, RHO, V3::new(0.03, 0.01, D / 2.0 - m * g / k), V3::zeros());
    let x0 = p.pos.clone();
    let mut sys =
        system(p, box_walls([0.04, 0.02, 0.05]), &l, &l, V3::new(0.0, 0.0, -g), dt, Integrator::SymplecticEuler, V3::zeros(), V3::new(0.04, 0.02, 0.05));
    for _ in 0..100_000 {
        sys.step().unwrap();
    }
    for (i, x) in sys.p.pos.iter().enumerate() {
        let d = x - x0[i];
        // No lateral force exists: lateral drift must be exactly zero.
        assert_eq!(d.x, 0.0, "particle {i} crept in x");
        assert_eq!(d.y, 0.0, "particle {i} crept in y");
        // Vertical: only rounding of the equilibrium, far below 1e-6 d.
        assert!(d.z.abs() < 1e-6 * D, "particle {i} moved {} m vertically", d.z);
        assert!(sys.p.vel[i].norm() < 1e-9, "particle {i} speed {}", sys.p.vel[i].norm());
    }
}

const SETTLE: &str = r#"
name = "settle_test"
seed = 7
[domain]
shape = "box"
size_m = [0.087, 0.015, 0.3]
[[species]]
name = "glass"
diameter_m = 3.0e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.97
e_t = 0.33
mu = 0.1
k_n = 1.0e4
k_t = "matched"
[contact.pw]
e_n = 0.97
e_t = 0.33
mu = 0.3
k_n = 1.0e4
k_t = "matched"
[[placement]]
species = "glass"
count = 3000
method = "lattice"
[time]
dt_coll_s = 1.0e-5
end_s = 0.4
"#;

fn build(text: &str, overrides: &[&str]) -> DemSystem {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let case = parse_case(Path::new("test.toml"), text, &ov).unwrap();
    spoutlab::dem::build(Path::new("test.toml"), &case).unwrap()
}

/// Solids fraction in the slab z0..z1 over the full cross-section, from the
/// exact volume of each sphere between the two planes.
fn slab_fraction(s: &DemSystem, z0: f64, z1: f64, area: f64) -> f64 {
    let cap = |r: f64, h: f64| std::f64::consts::PI * h * h * (3.0 * r - h) / 3.0; // cap of height h
    let below = |r: f64, zc: f64, z: f64| {
        // sphere volume below plane z
        let h = (z - (zc - r)).clamp(0.0, 2.0 * r);
        cap(r, h)
    };
    let mut v = 0.0;
    for i in 0..s.p.len() {
        let (r, zc) = (s.p.radius[i], s.p.pos[i].z);
        v += below(r, zc, z1) - below(r, zc, z0);
    }
    v / (area * (z1 - z0))
}

#[test]
fn poured_bed_settles_to_random_packing() {
    let mut sys = build(SETTLE, &[]);
    let steps = (0.4 / sys.dt).round() as u64;
    for _ in 0..steps {
        sys.step().unwrap();
    }
    // Bed surface: the mean of the highest tops in 2d-wide columns.
    let ncol = 14;
    let w = 0.087 / ncol as f64;
    let mut tops = vec![0.0f64; ncol];
    for i in 0..sys.p.len() {
        let c = ((sys.p.pos[i].x / w) as usize).min(ncol - 1);
        tops[c] = tops[c].max(sys.p.pos[i].z + sys.p.radius[i]);
    }
    let h = tops.iter().sum::<f64>() / ncol as f64;
    let phi = slab_fraction(&sys, 0.2 * h, 0.8 * h, 0.087 * 0.015);
    assert!((0.55..=0.64).contains(&phi), "interior solids fraction {phi} (bed height {h} m)");
    let ov = sys.current_max_overlap();
    assert!(ov < 0.01, "max overlap {ov} of d");
    assert!(sys.p.kinetic_energy() < 1e-6, "bed still moving: E_kin {}", sys.p.kinetic_energy());
}

#[test]
fn same_seed_same_bits_for_one_and_two_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut sys = build(SETTLE, &["placement.0.count=2400"]);
            for _ in 0..3000 {
                sys.step().unwrap();
            }
            sys.p.pos.iter().chain(sys.p.vel.iter()).chain(sys.p.omega.iter()).flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]).collect::<Vec<u64>>()
        })
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.len(), b.len());
    let diff = a.iter().zip(&b).filter(|(x, y)| x != y).count();
    assert_eq!(diff, 0, "{diff} of {} state words differ between 1 and 2 threads", a.len());
}
