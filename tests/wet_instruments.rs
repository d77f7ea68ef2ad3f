//! What the instruments see of wet particles (docs/ect.md and docs/piv.md,
//! "Wet particles" / "Wet beads"): the ECT sensor's water signal (wet
//! minus dry reading) is where and when the water is, the camera sees wet beads
//! darker and DIA reads wet regions as more dilute; both off by default.

mod common_gas;

use common_gas::glass_header;
use spoutlab::config::parse_case;
use spoutlab::dem::particles::Particles;
use spoutlab::instruments::ect::emulate::{FineGrid, Forward};
use spoutlab::instruments::ect::instrument::EctEmulator;
use spoutlab::instruments::ect::sensor::{maxwell_garnett, Sensor};
use spoutlab::instruments::ect::wet::MoistureModel;
use spoutlab::instruments::piv::camera::CameraDef;
use spoutlab::instruments::piv::emulate::{render, wet_shade, RenderMode, Snapshot};
use spoutlab::instruments::{Instrument, Observer, SampleContext, Wetness};
use spoutlab::io::checkpoint::{Checkpoint, Decoder, Encoder};
use spoutlab::report::Metrics;
use spoutlab::V3;
use std::path::Path;

fn num(m: &Metrics, k: &str) -> f64 {
    m.get(k).and_then(|v| v.as_f64()).unwrap_or_else(|| panic!("metric {k} missing in {m:?}"))
}

#[test]
fn a_uniformly_wet_medium_gives_the_capacitances_of_a_sensor_with_that_particle_permittivity() {
    let sensor = Sensor::seed_default();
    let grid = FineGrid { ng: sensor.pixels * 2, r: sensor.inner_radius_m, axis: (0.0, 0.0) };
    let (es, ew, phi, frac) = (sensor.particle_permittivity, 78.3, 0.137, 0.437);
    let eps_wet = MoistureModel::MaxwellGarnett.particle_permittivity(es, ew, phi);
    assert!((eps_wet - maxwell_garnett(es, ew, phi)).abs() < 1e-12);
    let n = grid.ng * grid.ng;
    let wet = Forward::new(&sensor, &grid).unwrap().capacitances(&vec![frac; n], Some(&vec![eps_wet; n])).unwrap();
    let mut as_dry = sensor.clone();
    as_dry.particle_permittivity = eps_wet;
    let reference = Forward::new(&as_dry, &grid).unwrap().capacitances(&vec![frac; n], None).unwrap();
    for (a, b) in wet.iter().zip(&reference) {
        assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
    }
    // and the water raises every pair's capacitance above the dry bed's
    let dry = Forward::new(&sensor, &grid).unwrap().capacitances(&vec![frac; n], None).unwrap();
    assert!(wet.iter().zip(&dry).all(|(w, d)| w > d));
}

/// A packed-ish bed of 6 mm beads filling the 0.14 m column between z = 0.02
/// and 0.08 m on a jittered cubic lattice (seeded), at rest.
fn column_bed() -> Particles {
    let (d, r0) = (6.0e-3, 0.07);
    let mut p = Particles::default();
    let step = 1.02 * d;
    let mut k = 0u64;
    let mut z = 0.02 + d / 2.0;
    while z < 0.08 {
        let mut y = d / 2.0;
        while y < 2.0 * r0 {
            let mut x = d / 2.0;
            while x < 2.0 * r0 {
                k += 1;
                let jitter = ((k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as f64 / (1u64 << 24) as f64 - 0.5) * 0.01 * d;
                if (x - r0).hypot(y - r0) < r0 - d / 2.0 {
                    p.push(0, d / 2.0, 2500.0, V3::new(x + jitter, y - jitter, z), V3::zeros());
                }
                x += step;
            }
            y += step;
        }
        z += step;
    }
    p
}

fn ect_case(moisture: &str) -> String {
    format!(
        r#"
name = "wet_ect"
seed = 7
[domain]
shape = "cylinder"
diameter_m = 0.14
height_m = 0.3
[[species]]
name = "glass"
diameter_m = 6.0e-3
density_kg_m3 = 2500.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = 0.3
k_n = 1.0e4
[[placement]]
species = "glass"
count = 10
method = "lattice"
[time]
dt_coll_s = 1.0e-5
end_s = 0.1
[instruments.ect]
sensor = "ect_seed"
planes_m = [0.05]
noise = 0.005
concentration_model = "maxwell-garnett"
tomograms = 0
moisture = "{moisture}"
water_permittivity = 78.3
"#
    )
}

/// Six frames of `bed`: the beads with x below the axis hold a water volume
/// fraction 0.021 f in frame f (a wetting front on one side), the others none.
fn sample_wetting(ect: &mut EctEmulator, bed: &Particles) {
    for f in 0..6 {
        let phi: Vec<f64> = (0..bed.len()).map(|k| if bed.pos[k].x < 0.07 { 0.021 * f as f64 } else { 0.0 }).collect();
        let wet = Wetness { x_w: phi.iter().map(|p| p * 0.4).collect(), water_volume_fraction: phi };
        ect.sample(&SampleContext { time_s: 0.01 * f as f64, particles: bed, wetness: Some(&wet) }).unwrap();
    }
}

fn ect_emulator(moisture: &str, out: &Path) -> EctEmulator {
    let path = out.join("case.toml");
    let text = ect_case(moisture);
    std::fs::write(&path, &text).unwrap();
    let case = parse_case(&path, &text, &[]).unwrap();
    EctEmulator::from_case(&path, &case, &case.instruments["ect"], "instruments.ect").unwrap()
}

fn ect_metrics(moisture: &str, bed: &Particles, out: &Path) -> Metrics {
    let mut ect = ect_emulator(moisture, out);
    sample_wetting(&mut ect, bed);
    ect.finish(&out.join("ect"), &out.join("plots")).unwrap()
}

#[test]
fn wet_ect_frames_survive_a_checkpoint_and_a_dry_checkpoint_has_no_trailer() {
    let bed = column_bed();
    let d = tempfile::tempdir().unwrap();
    let mut ect = ect_emulator("parallel", d.path());
    sample_wetting(&mut ect, &bed);
    let mut saved = Encoder::default();
    ect.save(&mut saved);
    let mut restored = ect_emulator("parallel", d.path());
    restored.restore(&mut Decoder::new(&saved.bytes)).unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let scores = |mut m: Metrics| {
        m.retain(|k, _| !["forward_solve_ms_per_frame", "frames_per_s", "setup_s"].contains(&k.as_str()));
        m
    };
    assert_eq!(scores(ect.finish(&a, &a.join("plots")).unwrap()), scores(restored.finish(&b, &b.join("plots")).unwrap()));
    for f in ["image_plane1.csv", "truth_water_plane1.csv", "caps_plane1.csv"] {
        assert!(std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    // the same frames without moisture encode as before (no trailer): 8
    // bytes fewer per frame flag and none of the wet maps
    let mut dry = ect_emulator("ignore", d.path());
    sample_wetting(&mut dry, &bed);
    let mut dry_bytes = Encoder::default();
    dry.save(&mut dry_bytes);
    assert!(saved.bytes.starts_with(&dry_bytes.bytes));
    assert!(saved.bytes.len() > 2 * dry_bytes.bytes.len());
}

#[test]
fn ect_sees_where_and_when_the_water_is_and_ignores_it_by_default() {
    let bed = column_bed();
    assert!(bed.len() > 1500, "{} beads", bed.len());
    let d = tempfile::tempdir().unwrap();
    let (wet_dir, dry_dir) = (d.path().join("wet"), d.path().join("dry"));
    std::fs::create_dir_all(&wet_dir).unwrap();
    std::fs::create_dir_all(&dry_dir).unwrap();
    let wet = ect_metrics("maxwell-garnett", &bed, &wet_dir);
    let water = num(&wet, "plane1_true_mean_water_fraction");
    for k in ["plane1_wet_signal_eps_p", "plane1_wet_signal_map_correlation", "plane1_wet_signal_series_correlation", "plane1_wet_signal_per_water"] {
        eprintln!("{k} = {:.4}", num(&wet, k));
    }
    // half the slab's beads (solids about 0.4) at a mean water fraction of 0.0525
    assert!(water > 0.005 && water < 0.02, "water fraction {water}");
    // Linearised Maxwell-Garnett: beads of 5.25 % water have eps 5.68 for
    // 5.0, which at solids 0.45 reads as +0.031 in eps_p under the dry
    // calibration for a slab water fraction of 0.024: about 1.3 per unit
    // water; the reconstruction's blur spreads it over the dry side.
    let slope = num(&wet, "plane1_wet_signal_per_water");
    assert!(slope > 0.65 && slope < 2.6, "signal per water {slope}");
    assert!(num(&wet, "plane1_wet_signal_eps_p") > 0.0);
    // a step across the axis against its image through the sensor's blur
    assert!(num(&wet, "plane1_wet_signal_map_correlation") > 0.7, "{wet:?}");
    assert!(num(&wet, "plane1_wet_signal_series_correlation") > 0.95, "{wet:?}");
    assert!(wet_dir.join("ect/truth_water_plane1.csv").exists());
    // the default ignores the water: no wet metrics, the dry images
    let dry = ect_metrics("ignore", &bed, &dry_dir);
    assert!(!dry.contains_key("plane1_wet_signal_eps_p"));
    assert!(!dry_dir.join("ect/truth_water_plane1.csv").exists());
    let image = |dir: &Path| std::fs::read(dir.join("ect/image_plane1.csv")).unwrap();
    assert_ne!(image(&wet_dir), image(&dry_dir));
    // the signal is what the water adds to the dry reading
    let added = num(&wet, "plane1_measured_mean_eps_p") - num(&dry, "plane1_measured_mean_eps_p");
    assert!((added - num(&wet, "plane1_wet_signal_eps_p")).abs() < 1e-9, "{added}");
    assert!(wet_dir.join("plots/ect_plane1_wet_signal.png").is_file());
}

#[test]
fn a_wet_bead_is_rendered_with_exp_minus_k_x_w_of_a_dry_beads_brightness() {
    let cam = CameraDef::load(Path::new("instruments/camera_608x1280.toml")).unwrap();
    let mut p = Particles::default();
    p.push(0, 1.5e-3, 2500.0, V3::new(0.0313, 0.0047, 0.0571), V3::zeros());
    let (k, x_w) = (13.7, 0.0431);
    let dry = Snapshot::of_particles(0.0, &p, None);
    let wet = Snapshot::of_particles(0.0, &p, Some((k, &[x_w])));
    assert_eq!(wet.beads[0].shade, wet_shade(k, x_w));
    let (rd, rw) = (render(&cam, &dry.beads, 0.015, RenderMode::Occlusion, 1), render(&cam, &wet.beads, 0.015, RenderMode::Occlusion, 1));
    let peak = |img: &[f32]| img.iter().cloned().fold(0.0f32, f32::max) as f64;
    let ratio = peak(&rw.img.data) / peak(&rd.img.data);
    assert!((ratio - (-k * x_w).exp()).abs() < 1e-6, "ratio {ratio}");
    assert_eq!(rd.visible, rw.visible);
    assert_eq!(wet_shade(0.0, 0.3), 1.0);
    assert_eq!(wet_shade(k, 0.0), 1.0);
}

fn piv_case(darkening: f64) -> String {
    let walls = r#""x-", "x+", "y-", "y+", "z-", "z+""#;
    format!("seed = 5\n{}", glass_header("wet_piv", [0.087, 0.015, 0.3], walls, 3e-3, 1e4, 0.3))
        + &format!(
            r#"[[placement]]
species = "glass"
count = 10
method = "lattice"
[time]
dt_coll_s = 5.0e-6
end_s = 0.1
[instruments.piv]
camera = "camera_608x1280"
pairs = 1
write_frames = false
wet_darkening = {darkening}
"#
        )
}

/// A bed of 3 mm beads 0.09 m deep filling the pseudo-2D box on a jittered
/// lattice, moving up at 0.05 m/s.
fn box_bed() -> Particles {
    let d = 3.0e-3;
    let mut p = Particles::default();
    let mut k = 0u64;
    let (mut z, step) = (d / 2.0, 1.04 * d);
    while z < 0.09 {
        let mut y = d / 2.0;
        while y < 0.015 - d / 2.0 {
            let mut x = d / 2.0 + if (k / 7).is_multiple_of(2) { 0.0 } else { 0.3 * d };
            while x < 0.087 - d / 2.0 {
                k += 1;
                let jitter = ((k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as f64 / (1u64 << 24) as f64 - 0.5) * 0.02 * d;
                p.push(0, d / 2.0, 2505.0, V3::new(x + jitter, y, z - jitter), V3::new(0.0, 0.0, 0.05));
                x += step;
            }
            y += step;
        }
        z += step;
    }
    p
}

fn piv_metrics(darkening: f64, bed: &Particles, out: &Path) -> Metrics {
    let path = out.join("case.toml");
    let text = piv_case(darkening);
    std::fs::write(&path, &text).unwrap();
    let case = parse_case(&path, &text, &[]).unwrap();
    let mut piv = spoutlab::instruments::piv::instrument::from_case(&path, &case, &case.instruments["piv"], "instruments.piv").unwrap();
    // the left half of the bed is wet (X_w 0.06), the right half dry
    let x_w: Vec<f64> = (0..bed.len()).map(|k| if bed.pos[k].x < 0.0435 { 0.06 } else { 0.0 }).collect();
    let wet = Wetness { water_volume_fraction: x_w.iter().map(|x| x / 0.4).collect(), x_w };
    let dt = piv.sample_interval_s();
    let mut moved = bed.clone();
    for t in [0.0, dt] {
        for k in 0..bed.len() {
            moved.pos[k] = bed.pos[k] + bed.vel[k] * t;
        }
        piv.sample(&SampleContext { time_s: t, particles: &moved, wetness: Some(&wet) }).unwrap();
    }
    piv.finish(&out.join("piv"), &out.join("plots")).unwrap()
}

#[test]
fn dia_reads_darker_wet_beads_as_more_dilute_and_the_default_camera_ignores_moisture() {
    let bed = box_bed();
    let d = tempfile::tempdir().unwrap();
    let (wet_dir, dry_dir) = (d.path().join("wet"), d.path().join("dry"));
    std::fs::create_dir_all(&wet_dir).unwrap();
    std::fs::create_dir_all(&dry_dir).unwrap();
    // exp(-15 x 0.06) = 0.41 of a dry bead's brightness
    let wet = piv_metrics(15.0, &bed, &wet_dir);
    for k in ["wet_x_w_visible_mean", "wet_dia_bias_wet_minus_dry", "wet_dia_error_x_w_correlation", "dia_eps3d_bias"] {
        eprintln!("{k} = {:.4}", num(&wet, k));
    }
    assert!((num(&wet, "wet_x_w_visible_max") - 0.06).abs() < 1e-9);
    assert!(num(&wet, "wet_dia_bias_wet_minus_dry") < -0.05, "{wet:?}");
    assert!(num(&wet, "wet_dia_error_x_w_correlation") < -0.5, "{wet:?}");
    assert!(wet_dir.join("piv/ia_moisture.csv").exists());
    let dry = piv_metrics(0.0, &bed, &dry_dir);
    assert!(!dry.contains_key("wet_x_w_visible_mean"));
    assert!(!dry_dir.join("piv/ia_moisture.csv").exists());
}
