//! The flow-regime classifier (`docs/regimes.md`) on synthetic averaged
//! fields and pressure signals built to be one regime each: a triple-spout
//! bed of 5 mm cells, spouts 0.145 m apart, a bed surface at 0.40 m.

mod common_gas;

use common_gas::glass_header;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use spoutlab::study::regime::{classify, spectral_peak, AveragedField, Classification, Regime, Thresholds};

const NX: usize = 87;
const NY: usize = 2;
const NZ: usize = 120;
const H: f64 = 0.005;
/// Rows of the bed (surface at 0.40 m).
const BED: usize = 80;
const SPOUTS: [f64; 3] = [0.0725, 0.2175, 0.3625];
const RATE: f64 = 250.0;
const ALL_WALLS: &str = r#""x-", "x+", "y-", "y+", "z-", "z+""#;

/// What each synthetic bed looks like.
struct Bed {
    /// Penetration of each spout's channel, fraction of the bed.
    reach: [f64; 3],
    /// RMS over mean v_z on each spout axis.
    intermittency: [f64; 3],
    /// RMS v_z of the background, m/s.
    background_rms: f64,
    /// Spouts 1 and 2 merge into one channel above this fraction of the bed.
    merge_above: Option<f64>,
}

struct Fields {
    mean: Vec<f64>,
    rms: Vec<f64>,
    eps: Vec<f64>,
}

const V_SPOUT: f64 = 2.3;

fn fields(b: &Bed) -> Fields {
    let n = NX * NY * NZ;
    let (mut mean, mut rms, mut eps) = (vec![f64::NAN; n], vec![f64::NAN; n], vec![0.0; n]);
    let col = |x: f64| (x / H).floor() as i64;
    for k in 0..BED {
        let z = k as f64 / BED as f64;
        for i in 0..NX {
            // A slowly descending annulus everywhere, the spouts' channels on top.
            let (mut v, mut r) = (-0.04, b.background_rms);
            let mut channel = |centre: f64, s: usize| {
                if (i as i64 - col(centre)).abs() <= 1 && z < b.reach[s] {
                    v = V_SPOUT * (1.0 - 0.5 * z);
                    r = b.intermittency[s] * v;
                }
            };
            match b.merge_above {
                Some(m) if z >= m => {
                    channel(0.5 * (SPOUTS[0] + SPOUTS[1]), 0);
                    channel(SPOUTS[2], 2);
                }
                _ => (0..3).for_each(|s| channel(SPOUTS[s], s)),
            }
            for j in 0..NY {
                let c = (k * NY + j) * NX + i;
                mean[c] = v;
                rms[c] = r;
                eps[c] = if r > 0.05 * V_SPOUT { 0.45 } else { 0.58 };
            }
        }
    }
    Fields { mean, rms, eps }
}

/// Pressure drop above the plate: 2 kPa mean, seeded white noise of 60 Pa,
/// plus a sine of `amplitude` Pa at 2.9 Hz.
fn drop(amplitude: f64, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..5000)
        .map(|n| 2000.0 + amplitude * (2.0 * std::f64::consts::PI * 2.9 * n as f64 / RATE).sin() + 60.0 * (rng.random::<f64>() - 0.5) * 12f64.sqrt())
        .collect()
}

fn run(b: &Bed, amplitude: f64) -> Classification {
    let f = fields(b);
    let field = AveragedField { n: [NX, NY, NZ], lo: [0.0; 3], h: [H; 3], mean_vz: &f.mean, rms_vz: &f.rms, solids_fraction: &f.eps };
    classify(&drop(amplitude, 11), RATE, &field, &SPOUTS, &Thresholds::default())
}

const STEADY: [f64; 3] = [0.3; 3];

#[test]
fn internal_spouts_are_a() {
    let c = run(&Bed { reach: [0.45, 0.52, 0.38], intermittency: STEADY, background_rms: 0.02, merge_above: None }, 0.0);
    assert_eq!(c.regime, Regime::A, "{c:?}");
    for (p, want) in c.features.penetration.iter().zip([0.45, 0.52, 0.38]) {
        assert!((p - want).abs() <= 1.5 / BED as f64, "penetration {p}, built {want}");
    }
    assert!((c.features.surface_m - BED as f64 * H).abs() < 1e-12);
}

#[test]
fn steady_spouts_through_the_surface_are_b_and_with_a_peak_c() {
    let bed = Bed { reach: [1.0; 3], intermittency: STEADY, background_rms: 0.02, merge_above: None };
    let b = run(&bed, 0.0);
    assert_eq!(b.regime, Regime::B, "{b:?}");
    assert_eq!(b.features.channels_near_surface, 3);
    let c = run(&bed, 250.0);
    assert_eq!(c.regime, Regime::C, "{c:?}");
    assert!((c.features.dominant_frequency_hz - 2.9).abs() <= RATE / 5000.0);
}

#[test]
fn jets_in_a_fluidized_background_are_d() {
    let c = run(&Bed { reach: [0.6, 0.7, 0.55], intermittency: [0.9; 3], background_rms: 0.5, merge_above: None }, 80.0);
    assert_eq!(c.regime, Regime::D, "{c:?}");
}

#[test]
fn contracted_spouts_are_e_when_alternating_and_f_when_blocking_periodically() {
    let e = run(&Bed { reach: [1.0; 3], intermittency: [1.3, 1.2, 0.3], background_rms: 0.02, merge_above: Some(0.6) }, 250.0);
    assert_eq!(e.regime, Regime::E, "{e:?}");
    assert_eq!(e.features.channels_near_surface, 2);
    let f = run(&Bed { reach: [1.0; 3], intermittency: STEADY, background_rms: 0.02, merge_above: Some(0.6) }, 250.0);
    assert_eq!(f.regime, Regime::F, "{f:?}");
}

#[test]
fn white_noise_has_no_dominant_peak() {
    let (_, p) = spectral_peak(&drop(0.0, 5), RATE, 0.15, 30.0);
    assert!(p < Thresholds::default().peak_power / 3.0, "noise power in the band {p}");
}

#[test]
fn the_regime_map_studies_keep_the_windbox_matched_at_every_point() {
    use spoutlab::gas::windbox::background_open_fraction;
    for name in ["scene_c_regime_map.toml", "scene_c_regime_map_full.toml"] {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/studies").join(name);
        let spec = spoutlab::study::spec::load(&p).unwrap();
        let plan = spoutlab::study::plan::Plan::expand(&p, &spec).unwrap();
        assert_eq!(plan.regime_drop.as_deref(), Some("plate_0.01"));
        assert!(plan.variants.len() >= 9, "{name}: {} points", plan.variants.len());
        for i in 0..plan.variants.len() {
            let case = spoutlab::config::load_case(&plan.base, &plan.overrides(i)).unwrap();
            let g = case.gas.as_ref().unwrap();
            let phi = background_open_fraction(g, g.windbox.as_ref().unwrap().background_open_fraction).unwrap();
            let u_sp = g.inlet[0].velocity_m_s;
            assert!(g.inlet.iter().all(|s| s.velocity_m_s == u_sp), "{name} variant {i}: the three spouts together");
            assert!((phi - g.background_velocity_m_s / u_sp).abs() < 1e-12, "{name} variant {i}: phi {phi}");
        }
    }
}

/// A small pseudo-2D spouted bed with the analysis of scene C (pressure
/// drop 0.01 m above the plate, averaged fields), 0.06 s.
fn spouted_case() -> String {
    glass_header("regime_probe", [0.075, 0.01, 0.3], ALL_WALLS, 3e-3, 1e4, 0.3)
        + r#"[[placement]]
species = "glass"
count = 600
method = "lattice"
region_max_m = [0.075, 0.01, 0.1]
[time]
dt_coll_s = 1.0e-5
end_s = 0.06
[gas]
cells = [15, 1, 60]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.2
[[gas.inlet]]
name = "spout"
min_m = [0.035, 0.0]
max_m = [0.040, 0.01]
velocity_m_s = 30.0
[analysis]
start_s = 0.0
every_s = 0.002
[[analysis.pressure_drop]]
name = "plate_0.01"
heights_m = [0.01, 0.3]
"#
}

#[test]
fn a_run_folder_is_classified_from_its_truth_and_report() {
    use std::process::Command;
    let d = std::env::temp_dir().join(format!("spoutlab-regime-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("case.toml"), spouted_case()).unwrap();
    let bin = env!("CARGO_BIN_EXE_spoutlab");
    let st =
        Command::new(bin).args(["run", "--threads", "2", "--set", "output.plots=false", "--out"]).arg(d.join("run")).arg(d.join("case.toml")).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let out = Command::new(bin).args(["study", "regime"]).arg(d.join("run")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap();
    let f = &v["features"];
    assert_eq!(f["penetration"].as_array().unwrap().len(), 1, "one spout: {v}");
    let surface = f["surface_m"].as_f64().unwrap();
    // 600 beads in 25 x 3 x 8 lattice layers of 3 mm about 0.024 m deep, a
    // bed that has only started to expand in 0.06 s.
    assert!(surface > 0.015 && surface < 0.1, "surface {surface} m");
    assert!("ABCDEF".contains(v["regime"].as_str().unwrap()));

    let bad = Command::new(bin).args(["study", "regime", "--drop", "nope"]).arg(d.join("run")).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("/analysis/series/drop_nope"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}
