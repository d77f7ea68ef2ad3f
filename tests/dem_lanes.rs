//! The pair loop's AVX2 kernel (four contacts per evaluation) against the
//! one-pair-at-a-time scalar loop: whole runs give the same bits with SIMD
//! on and off, for a monodisperse bed that settles (contacts starting,
//! ending, sticking and sliding), a polydisperse one with large particles
//! whose neighbour rows are longer than the kernel's block, and a bed with
//! per-particle restitution (the wet loop).

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use spoutlab::config::parse_case;
use spoutlab::dem::damping::{PerParticleRestitution, RestitutionTable};
use spoutlab::dem::DemSystem;
use spoutlab::simd;
use std::path::Path;

const BED: &str = r#"
name = "lanes_test"
seed = 11
[domain]
shape = "box"
size_m = [0.06, 0.012, 0.2]
[[species]]
name = "glass"
diameter_m = 2.7e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.91
e_t = 0.37
mu = 0.23
k_n = 1.3e4
k_t = "matched"
[contact.pw]
e_n = 0.87
e_t = 0.41
mu = 0.31
k_n = 1.3e4
k_t = "matched"
[[placement]]
species = "glass"
count = 1400
method = "lattice"
[time]
dt_coll_s = 7.3e-6
end_s = 0.1
"#;

/// A polydisperse bed: four 15 mm spheres placed first (lowest indices, so
/// their half-list rows hold all their neighbours, more than 64), then 2.7
/// mm beads added at random around them, dense near the bottom.
fn poly_bed() -> String {
    let head = BED.split("[[species]]").next().unwrap().replace("size_m = [0.06, 0.012, 0.2]", "size_m = [0.06, 0.03, 0.1]");
    let laws = &BED[BED.find("[contact.pp]").unwrap()..BED.find("[[placement]]").unwrap()];
    let time = &BED[BED.find("[time]").unwrap()..];
    format!(
        r#"{head}[[species]]
name = "big"
diameter_m = 15.0e-3
density_kg_m3 = 2505.0
[[species]]
name = "glass"
diameter_m = 2.7e-3
density_kg_m3 = 2505.0
{laws}[[placement]]
species = "big"
count = 4
method = "random"
region_min_m = [0.0, 0.0, 0.005]
region_max_m = [0.06, 0.03, 0.035]
[[placement]]
species = "glass"
count = 1700
method = "random"
region_max_m = [0.06, 0.03, 0.04]
{time}"#
    )
}

fn build(text: &str) -> DemSystem {
    let case = parse_case(Path::new("lanes.toml"), text, &[]).unwrap();
    spoutlab::dem::build(Path::new("lanes.toml"), &case).unwrap()
}

/// Every state word after `steps` steps, with SIMD on or off.
fn run(text: &str, steps: usize, wet: bool, on: bool) -> (Vec<u64>, u64) {
    simd::with_enabled(on, || {
        let mut sys = build(text);
        if wet {
            with_random_restitution(&mut sys);
        }
        for _ in 0..steps {
            sys.step().unwrap();
        }
        let words = sys
            .p
            .pos
            .iter()
            .chain(&sys.p.vel)
            .chain(&sys.p.omega)
            .chain(&sys.p.force)
            .chain(&sys.p.torque)
            .flat_map(|v| [v.x, v.y, v.z])
            .map(f64::to_bits)
            .collect();
        (words, sys.stats.pp_collisions)
    })
}

/// Per-particle e_n drawn in [0.35, 0.95] (seeded), as a wet bed has.
fn with_random_restitution(sys: &mut DemSystem) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let e_n: Vec<f64> = (0..sys.p.len()).map(|_| rng.random_range(0.35..0.95)).collect();
    let m = sys.p.mass[0];
    let (pp, pw, dt) = (sys.pp, sys.pw, sys.dt);
    sys.restitution = Some(PerParticleRestitution {
        e_n,
        e_wall: 0.83,
        pp: RestitutionTable::new(&pp, 0.3, 0.97, m / 2.0, dt),
        pw: RestitutionTable::new(&pw, 0.3, 0.97, m, dt),
    });
}

fn assert_same_bits(text: &str, steps: usize, wet: bool, what: &str) {
    if !simd::with_enabled(true, simd::enabled) {
        eprintln!("{what}: this CPU has no AVX2 + FMA; only the scalar loop exists here");
        return;
    }
    let (on, collisions) = run(text, steps, wet, true);
    let (off, _) = run(text, steps, wet, false);
    // The bed must have collided a lot, or the comparison would be vacuous.
    assert!(collisions > 1000, "{what}: only {collisions} collisions");
    let diff = on.iter().zip(&off).filter(|(a, b)| a != b).count();
    assert_eq!(diff, 0, "{what}: {diff} of {} state words differ between the AVX2 and scalar pair loops", on.len());
}

#[test]
fn settling_bed_same_bits_with_and_without_simd() {
    assert_same_bits(BED, 6000, false, "monodisperse bed");
}

#[test]
fn polydisperse_bed_with_long_rows_same_bits_with_and_without_simd() {
    let text = poly_bed();
    // The large spheres' rows are longer than the kernel's block of 64.
    let mut sys = build(&text);
    sys.step().unwrap();
    let longest = sys.nl.start.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!(longest > 64, "longest neighbour row {longest}");
    assert_same_bits(&text, 6000, false, "polydisperse bed");
}

#[test]
fn per_particle_restitution_same_bits_with_and_without_simd() {
    assert_same_bits(BED, 6000, true, "wet bed");
}
