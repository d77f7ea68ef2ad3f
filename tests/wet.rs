//! Wet particles and droplets (`docs/wet.md`) against independent answers:
//! capture conserves mass and momentum [4.12]-[4.15]; the moisture
//! restitution [4.17] and the pair's harmonic mean [4.18] in real DEM
//! collisions; evaporation of one particle against the Gunn / Clausius-
//! Clapeyron rate integrated here; the heat balance against the mixing
//! rule and the exponential relaxation; a short coupled run with droplets.

mod common_gas;

use common_gas::glass_header;
use spoutlab::config::case::{Integrator, PairLaw};
use spoutlab::config::parse_case;
use spoutlab::config::wet::RestitutionModel;
use spoutlab::dem::particles::Particles;
use spoutlab::dem::probe::{self, run_impact};
use spoutlab::dem::DemSystem;
use spoutlab::sim::Simulation;
use spoutlab::wet::evaporation::{advance, Drop, Surroundings};
use spoutlab::wet::restitution::{harmonic_mean, MoistureRestitution};
use spoutlab::wet::{Droplets, Wet, WetParams};
use spoutlab::V3;
use std::f64::consts::PI;
use std::path::Path;

const D: f64 = 4.0e-3;
const RHO: f64 = 2526.0;

fn law(e_n: f64) -> PairLaw {
    PairLaw { e_n, e_t: 0.33, mu: 0.1, k_n: 1.0e4, k_t: None }
}

fn params(model: RestitutionModel, mass_change: bool, evaporation: bool) -> WetParams {
    WetParams {
        model,
        law: MoistureRestitution { e_dry: 0.94, e_sat: 0.13 },
        mass_change,
        volume_growth: false,
        evaporation,
        t_gas: 301.7,
        cp_dry: 837.0,
        every_s: 0.01,
        average_from_s: 0.0,
        end_s: 1.0,
        stages: 3,
        map: spoutlab::wet::MapBins { n: [5, 5], lo: [0.0, 0.0], h: [0.02, 0.02] },
        spray: None,
        seed: 3,
        drag: Default::default(),
        mu: 1.81e-5,
        dt_flow: 1.0e-4,
    }
}

fn stage(dem: &DemSystem, par: WetParams, t0: f64) -> Wet {
    let m: Vec<f64> = dem.p.mass.clone();
    let v: Vec<f64> = dem.p.radius.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).collect();
    let drops = Droplets { d: 4.0e-4, rho: 998.0, t: 318.4, ..Default::default() };
    Wet::new(par, m, v, 0.0, t0, drops)
}

fn system(p: Particles, e: f64, dt: f64) -> DemSystem {
    probe::system(
        p,
        vec![probe::plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])],
        &law(e),
        &law(e),
        V3::zeros(),
        dt,
        Integrator::SymplecticEuler,
        V3::zeros(),
        V3::repeat(0.1),
    )
}

#[test]
fn capture_conserves_mass_and_momentum_and_leaves_no_droplet() {
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, 0.05), V3::zeros());
    p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, 0.0563), V3::new(0.13, 0.0, -0.07));
    let mut dem = system(p, 0.9, 1.3e-5);
    dem.step().unwrap();
    let mut wet = stage(&dem, params(RestitutionModel::Variable, true, false), 300.0);
    // Three droplets rising fast along the axis through both particles,
    // one passing beside them; the path over the step is longer than a
    // particle (no test at the step's end alone would see the hit).
    let v_d = [V3::new(0.3, -0.2, 41.3), V3::new(-0.11, 0.05, 37.9), V3::new(0.0, 0.0, 44.0)];
    let x_d = [V3::new(0.0501, 0.0499, 0.043), V3::new(0.0499, 0.0502, 0.041), V3::new(0.05, 0.0572, 0.046)];
    for k in 0..3 {
        wet.drops.pos.push(x_d[k]);
        wet.drops.vel.push(v_d[k]);
        wet.drops.coef.push(0.0);
    }
    let m_d = wet.drops.mass();
    let mom = |dem: &DemSystem, wet: &Wet| (0..2).fold(V3::zeros(), |a, i| a + dem.p.vel[i] * dem.p.mass[i]) + wet.drops.momentum();
    let mass = |dem: &DemSystem, wet: &Wet| dem.p.mass.iter().sum::<f64>() + m_d * wet.drops.len() as f64;
    let (m0, p0) = (mass(&dem, &wet), mom(&dem, &wet));
    let dt = 3.0e-4;
    // Unchanged velocities over the step (no drag): the momentum each
    // droplet brings is its own.
    let next: Vec<(V3, V3)> = (0..3).map(|k| (x_d[k] + v_d[k] * dt, v_d[k])).collect();
    let captured = wet.settle_moves(&mut dem, &next);
    assert_eq!(captured, 2);
    assert_eq!(wet.drops.len(), 1, "the droplet beside the particles flies on");
    assert!((mass(&dem, &wet) - m0).abs() <= 1e-15 * m0, "mass {} vs {m0}", mass(&dem, &wet));
    let p1 = mom(&dem, &wet);
    assert!((p1 - p0).norm() <= 1e-14 * p0.norm(), "momentum {p1:?} vs {p0:?}");
    // Both droplets on the axis hit the lower particle first.
    assert!((wet.moisture.water[0] - 2.0 * m_d).abs() <= 1e-20);
    assert_eq!(wet.moisture.water[1], 0.0);
    assert_eq!(dem.p.pos[0], V3::new(0.05, 0.05, 0.05), "position unchanged");
    assert_eq!(wet.stats.captured, 2);
    // The third droplet passes 7.2 mm off the axis, beyond r_p + r_d = 2.2 mm.
    let next: Vec<(V3, V3)> = vec![(wet.drops.pos[0] + V3::new(0.0, 0.0, 0.02), v_d[2])];
    assert_eq!(wet.settle_moves(&mut dem, &next), 0);
}

/// A head-on collision of two 4 mm beads with per-particle restitution
/// from moisture contents `x` (the wet stage's own path into the DEM);
/// returns the measured restitution.
fn wet_pair(x: [f64; 2], steps_per_contact: f64) -> (f64, [f64; 2]) {
    let m = RHO * PI * D.powi(3) / 6.0;
    let tc = spoutlab::dem::contact::LawConst::from_law(&law(0.94)).contact_time(m / 2.0);
    let dt = tc / steps_per_contact;
    let v = 0.73;
    let gap0 = (10.0 + 0.37) * v * dt;
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05 - D / 2.0 - gap0 / 2.0, 0.05, 0.05), V3::new(v / 2.0, 0.0, 0.0));
    p.push(0, D / 2.0, RHO, V3::new(0.05 + D / 2.0 + gap0 / 2.0, 0.05, 0.05), V3::new(-v / 2.0, 0.0, 0.0));
    let mut dem = system(p, 0.94, dt);
    let mut wet = stage(&dem, params(RestitutionModel::Variable, false, false), 300.0);
    for i in 0..2 {
        wet.moisture.water[i] = wet.moisture.dry_mass[i] * x[i] / (1.0 - x[i]);
    }
    spoutlab::wet::build::install(&mut wet, &mut dem, 0.94);
    let e = [wet.e_n(0), wet.e_n(1)];
    let imp =
        run_impact(&mut dem, |s| (s.p.pos[1] - s.p.pos[0]).norm() - D, |s| (s.p.vel[0] - s.p.vel[1]).dot(&(s.p.pos[1] - s.p.pos[0]).normalize()), 80.0 * tc)
            .unwrap();
    (imp.e_n, e)
}

#[test]
fn moisture_restitution_limits_and_harmonic_mean() {
    let law = MoistureRestitution { e_dry: 0.91, e_sat: 0.17 };
    assert_eq!(law.e_n(0.0), 0.91);
    assert!((law.e_n(3.0) - 0.17).abs() < 1e-12);
    // 10^(-5 X): X = 0.2 leaves a tenth of the span.
    assert!((law.e_n(0.2) - (0.17 + 0.074)).abs() < 1e-12);
    for e in [0.13, 0.5, 0.94] {
        assert!((harmonic_mean(e, e) - e).abs() < 1e-15);
    }
    assert!((harmonic_mean(0.2, 0.8) - 0.32).abs() < 1e-15);
}

#[test]
fn collisions_rebound_with_the_harmonic_mean_restitution() {
    for spc in [17.3, 29.7] {
        // Dry with wet, and two equally wet particles.
        for x in [[0.0, 0.071], [0.013, 0.13], [0.046, 0.046]] {
            let (e, e_ab) = wet_pair(x, spc);
            let target = harmonic_mean(e_ab[0], e_ab[1]);
            assert!((e - target).abs() <= 0.01 * target, "X = {x:?}, {spc} steps: e {e} vs harmonic mean {target} of {e_ab:?}");
        }
    }
}

#[test]
fn wet_particle_on_a_wall_rebounds_with_the_harmonic_mean() {
    let m = RHO * PI * D.powi(3) / 6.0;
    let e_w = 0.94;
    let tc = spoutlab::dem::contact::LawConst::from_law(&law(e_w)).contact_time(m);
    let dt = tc / 21.9;
    let v = 0.61;
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, D / 2.0 + 10.43 * v * dt), V3::new(0.0, 0.0, -v));
    let mut dem = system(p, e_w, dt);
    let mut wet = stage(&dem, params(RestitutionModel::Variable, false, false), 300.0);
    wet.moisture.water[0] = wet.moisture.dry_mass[0] * 0.09;
    spoutlab::wet::build::install(&mut wet, &mut dem, e_w);
    let target = harmonic_mean(wet.e_n(0), e_w);
    let imp = run_impact(&mut dem, |s| s.p.pos[0].z - D / 2.0, |s| -s.p.vel[0].z, 80.0 * tc).unwrap();
    assert!((imp.e_n - target).abs() <= 0.01 * target, "e {} vs {target}", imp.e_n);
}

/// Gunn's correlation, written out again here.
fn gunn_here(eps: f64, re: f64, pr: f64) -> f64 {
    (7.0 - 10.0 * eps + 5.0 * eps.powi(2)) * (1.0 + 0.7 * re.powf(0.2) * pr.powf(1.0 / 3.0))
        + (1.33 - 2.4 * eps + 1.2 * eps.powi(2)) * re.powf(0.7) * pr.powf(1.0 / 3.0)
}

#[test]
fn single_particle_evaporation_follows_the_correlation_and_stops_at_zero() {
    let (eps, slip, rho, mu, t_g) = (0.63, 1.37, 1.17, 1.81e-5, 318.0);
    let (m_dry, cp) = (RHO * PI * D.powi(3) / 6.0, 837.0);
    let env = Surroundings { eps, slip, rho, mu, t_gas: t_g };
    let w0 = 3.1e-7;
    // The same balance integrated independently: RK4 at a fine step,
    // saturation pressure from Clausius-Clapeyron through (298.15 K, 3169.9 Pa).
    let (lam, dv, cpa, mw, r) = (0.0262, 2.6e-5, 1005.0, 0.018015, 8.314462618);
    let re = eps * rho * slip * D / mu;
    let area = PI * D * D;
    let k = gunn_here(eps, re, mu / (rho * dv)) * dv / D;
    let alpha = gunn_here(eps, re, cpa * mu / lam) * lam / D;
    let h = |t: f64| 2.501e6 - 2370.0 * (t - 273.15);
    let w_star = |t: f64| 3169.9 * (2.442e6 * mw / r * (1.0 / 298.15 - 1.0 / t)).exp() * mw / (r * t);
    let f = |w: f64, t: f64| {
        let phi = if w > 0.0 { k * area * w_star(t) } else { 0.0 };
        (-phi, (alpha * area * (t_g - t) - phi * h(t)) / (m_dry * cp + w * 4182.0))
    };
    let (mut w, mut t, mut time) = (w0, 296.0, 0.0);
    let fine = 2.0e-4;
    let mut truth = vec![(0.0, w0)];
    while w > 0.0 {
        let (a1, b1) = f(w, t);
        let (a2, b2) = f(w + 0.5 * fine * a1, t + 0.5 * fine * b1);
        let (a3, b3) = f(w + 0.5 * fine * a2, t + 0.5 * fine * b2);
        let (a4, b4) = f(w + fine * a3, t + fine * b3);
        w += fine / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        t += fine / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        time += fine;
        truth.push((time, w.max(0.0)));
    }
    let t_dry = time;
    assert!(t_dry > 1.0 && t_dry < 1000.0, "dry after {t_dry} s");
    // The model at its own step (a flow step that divides nothing here).
    let dt = 1.07e-4;
    let mut p = Drop { d: D, m_dry, water: w0, t: 296.0 };
    let (mut time, mut lost, mut steps) = (0.0, 0.0, 0u32);
    let mut k_truth = 0;
    let mut dry_at = f64::NAN;
    while time < 1.3 * t_dry {
        lost += advance(&mut p, &env, cp, true, dt);
        time += dt;
        steps += 1;
        assert!(p.water >= 0.0, "negative moisture {} at {time}", p.water);
        if p.water == 0.0 && dry_at.is_nan() {
            dry_at = time;
        }
        while k_truth + 1 < truth.len() && truth[k_truth + 1].0 <= time {
            k_truth += 1;
        }
        let (tt, wt) = truth[k_truth];
        if wt > 0.2 * w0 && time - tt < 1e-9 + fine {
            assert!((p.water - wt).abs() <= 0.02 * wt + w0 * 1e-3, "t = {time}: {} vs {wt}", p.water);
        }
    }
    assert_eq!(p.water, 0.0);
    // All of it evaporated: the sum of the steps' losses to its round-off.
    assert!((lost - w0).abs() <= f64::from(steps) * f64::EPSILON * w0, "evaporated {lost} of {w0}");
    assert!((dry_at - t_dry).abs() <= 0.02 * t_dry, "dry at {dry_at} s vs {t_dry} s");
}

#[test]
fn heat_balance_mixes_droplets_and_relaxes_exponentially() {
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, 0.05), V3::zeros());
    let mut dem = system(p, 0.9, 1.3e-5);
    let mut wet = stage(&dem, params(RestitutionModel::Constant, true, false), 293.4);
    let (m0, cp, cw) = (wet.moisture.dry_mass[0], 837.0, 4182.0);
    let (t_p, t_d) = (293.4, wet.drops.t);
    let n = 37;
    for _ in 0..n {
        wet.capture_on(&mut dem, 0, V3::zeros());
    }
    let m_w = n as f64 * wet.drops.mass();
    // Every droplet's heat with the particle's: the heat-capacity-weighted mean.
    let mixed = (m0 * cp * t_p + m_w * cw * t_d) / (m0 * cp + m_w * cw);
    assert!((wet.moisture.temperature[0] - mixed).abs() <= 1e-12 * mixed, "{} vs {mixed}", wet.moisture.temperature[0]);
    // Then, evaporation off, it relaxes to the gas by convection at the
    // Gunn rate: T_g + (T - T_g) exp(-alpha A t / C).
    let env = Surroundings { eps: 0.71, slip: 0.83, rho: 1.18, mu: 1.81e-5, t_gas: 333.0 };
    let (ha, _) = spoutlab::wet::evaporation::coefficients(D, &env);
    let c = m0 * cp + m_w * cw;
    let mut s = Drop { d: D, m_dry: m0, water: m_w, t: wet.moisture.temperature[0] };
    let dt = 1.13e-3;
    let mut time = 0.0;
    for step in 1..=20000 {
        assert_eq!(advance(&mut s, &env, cp, false, dt), 0.0);
        time += dt;
        if step % 2000 == 0 {
            let exact = 333.0 + (mixed - 333.0) * (-ha * time / c).exp();
            assert!((s.t - exact).abs() <= 1e-4 * (333.0 - mixed).abs(), "t = {time}: {} vs {exact}", s.t);
        }
    }
    assert_eq!(s.water, m_w, "no evaporation: the water stays");
}

/// A small spouted bed with droplets through the spout (0.03 s): droplets
/// are injected and captured, water is conserved, every droplet is
/// accounted for, and the same seed gives the same state on 1 and 2 threads.
fn small_case() -> String {
    let walls = r#""x-", "x+", "y-", "y+", "z-", "z+""#;
    format!("seed = 5\n{}", glass_header("wet_small", [0.045, 0.012, 0.2], walls, 3e-3, 1e4, 0.1))
        + r#"[[placement]]
species = "glass"
count = 600
method = "lattice"
region_max_m = [0.045, 0.012, 0.06]
[time]
dt_coll_s = 1.0e-5
end_s = 0.03
snapshot_every_s = 0.01
[gas]
cells = [9, 2, 40]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.0
temperature_k = 333.15
[[gas.inlet]]
name = "spout"
min_m = [0.0175, 0.0]
max_m = [0.0275, 0.012]
velocity_m_s = 25.0
[wet]
evaporation = true
[wet.droplets]
inlet = "spout"
rate_per_s = 2.0e5
diameter_m = 4.0e-4
"#
}

fn run_small(threads: usize) -> Simulation {
    let case = parse_case(Path::new("wet_small.toml"), &small_case(), &[]).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sim = Simulation::build(Path::new("wet_small.toml"), &case).unwrap();
        let steps = (0.03 / 1.0e-5_f64).round() as u64;
        sim.advance(steps).unwrap();
        sim
    })
}

#[test]
fn coupled_run_with_droplets_conserves_water_and_is_deterministic() {
    let a = run_small(1);
    let w = a.wet.as_ref().unwrap();
    let st = w.stats;
    assert_eq!(st.injected, 6000, "2e5 drops/s for 0.03 s");
    assert!(st.captured > 0, "{st:?}");
    assert_eq!(st.injected, st.captured + st.left_top + st.on_walls + w.drops.len() as u64, "{st:?}");
    let held: f64 = w.moisture.water.iter().sum();
    let m_d = w.drops.mass();
    assert!((st.water_captured_kg - st.captured as f64 * m_d).abs() <= 1e-12 * st.water_captured_kg);
    assert!((st.water_captured_kg - st.water_evaporated_kg - held).abs() <= 1e-12 * st.water_captured_kg);
    assert!(st.water_evaporated_kg > 0.0);
    // Mass change: every particle's mass is its dry mass plus its water.
    for i in 0..a.dem.p.len() {
        assert!((a.dem.p.mass[i] - (w.moisture.dry_mass[i] + w.moisture.water[i])).abs() <= 1e-15 * a.dem.p.mass[i]);
    }
    let b = run_small(2);
    assert_eq!(a.dem.p.pos, b.dem.p.pos);
    assert_eq!(w.to_words(), b.wet.as_ref().unwrap().to_words());
}

/// All files under `dir`, by path relative to it.
fn files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut std::collections::BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(p.strip_prefix(root).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// report.json without wall/CPU times and the run's start (keys holding
/// `_s` timings of the stages, rates, `started_at`, `resumed_from_s`).
fn report_without_timings(dir: &Path) -> serde_json::Value {
    const TIMINGS: [&str; 11] = [
        "wall_time_s",
        "stages_s",
        "started_at",
        "resumed_from_s",
        "runtime_s",
        "cpu_gas_s",
        "cpu_coupling_s",
        "cpu_dem_s",
        "particle_steps_per_s",
        "piv_analysis_s",
        "piv_vectors_per_s",
    ];
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| !TIMINGS.contains(&k.as_str()));
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    strip(&mut v);
    v
}

/// The small wet bed (0.03 s, 3000 collision steps, flow step 10 of them)
/// run by the binary with checkpoints every 0.0071 s (710 steps), aborted
/// (as SIGKILL would) after step `abort_at` when given.
fn run_wet_binary(case: &Path, out: &Path, extra: &[&str], abort_at: Option<u64>) -> std::process::Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_spoutlab"));
    c.arg("run").arg(case).arg("--out").arg(out).args(["--threads", "2", "--checkpoint-every", "0.0071"]).args(extra);
    c.env_remove("SPOUTLAB_TEST_ABORT_AT_STEP");
    if let Some(s) = abort_at {
        c.env("SPOUTLAB_TEST_ABORT_AT_STEP", s.to_string());
    }
    c.output().unwrap()
}

#[test]
fn a_killed_wet_run_resumes_to_the_same_outputs() {
    let d = std::env::temp_dir().join(format!("spoutlab-wet-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let case = d.join("wet_small.toml");
    // With the analysis (pressure drop) so that its series resume too.
    let mut text = small_case() + "[analysis]\nstart_s = 0.004\nevery_s = 0.0013\n[[analysis.pressure_drop]]\nname = \"bed\"\nheights_m = [0.0, 0.1]\n";
    // And a camera that sees the wet beads darker, its pairs on both sides
    // of the checkpoints (its sampled moisture resumes too).
    text += "[instruments.piv]\ncamera = \"camera_608x1280\"\nstart_s = 0.012\npairs = 3\npair_every_s = 0.006\nwet_darkening = 20.0\n";
    std::fs::write(&case, text.replace("[wet]\n", "[wet]\nevery_s = 0.0023\n")).unwrap();
    let reference = d.join("reference");
    let o = run_wet_binary(&case, &reference, &[], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = report_without_timings(&reference);
    assert_eq!(r["wet"]["stats"]["injected"].as_u64(), Some(6000), "{}", r["wet"]);
    assert!(r["wet"]["stats"]["captured"].as_u64().unwrap() > 0);
    let piv = &r["instruments"]["piv"]["metrics"];
    assert!(piv["wet_x_w_visible_max"].as_f64().is_some_and(|x| x > 0.0), "{piv}");
    let a = files(&reference);
    assert!(a.contains_key("truth.h5") && !a.contains_key("checkpoint.bin"), "{:?}", a.keys());
    wet_truth_matches_the_report(&reference, &r);
    stages_split_the_series(&r);
    assert!(a.contains_key("plots/wet_stages.png"), "{:?}", a.keys());
    // 1930 lies between the checkpoints at 1420 and 2130 (the run goes back
    // to 1420, droplets in flight, the droplet stream mid-way, the series
    // half sampled); 3000 is after the last step, before the outputs.
    for abort_at in [1930u64, 3000] {
        let out = d.join(format!("killed_{abort_at}"));
        let o = run_wet_binary(&case, &out, &[], Some(abort_at));
        assert!(o.status.code().is_none(), "abort at {abort_at}: {:?} {}", o.status, String::from_utf8_lossy(&o.stderr));
        assert!(out.join("checkpoint.bin").is_file() && !out.join("report.json").exists());
        let o = run_wet_binary(&case, &out, &["--resume"], None);
        assert!(o.status.success(), "resume after {abort_at}: {}", String::from_utf8_lossy(&o.stderr));
        let b = files(&out);
        assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "abort at {abort_at}");
        for (name, bytes) in &a {
            if name != "report.json" && name != "report.html" {
                assert!(*bytes == b[name], "abort at {abort_at}: {name} differs");
            }
        }
        assert_eq!(r, report_without_timings(&out), "abort at {abort_at}: report.json differs beyond timings");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Two beads at rest, `gap` (m) apart beyond touching; the first one's
/// stage grows with its water ([4.15]).
fn growth_pair(gap: f64, growth: bool) -> (DemSystem, Wet) {
    let mut p = Particles::default();
    p.push(0, D / 2.0, RHO, V3::new(0.05, 0.05, 0.05), V3::zeros());
    p.push(0, D / 2.0, RHO, V3::new(0.05 + D + gap, 0.05, 0.05), V3::zeros());
    let mut dem = system(p, 0.9, 1.3e-5);
    let mut par = params(RestitutionModel::Constant, true, false);
    par.volume_growth = growth;
    let mut wet = stage(&dem, par, 300.0);
    spoutlab::wet::build::install(&mut wet, &mut dem, 0.9);
    (dem, wet)
}

#[test]
fn volume_growth_adds_the_water_volume_and_the_contact_sees_the_new_radius() {
    let n = 23;
    let (r0, m0) = (D / 2.0, RHO * PI * D.powi(3) / 6.0);
    let v_drop = PI / 6.0 * 4.0e-4f64.powi(3);
    // The growth of r from 23 droplets of 0.4 mm: V' = V_0 + 23 V_d.
    let r_grown = (r0.powi(3) + n as f64 * v_drop * 3.0 / (4.0 * PI)).cbrt();
    let gap = 0.5 * (r_grown - r0);
    let (mut dem, mut wet) = growth_pair(gap, true);
    dem.step().unwrap();
    assert_eq!(dem.p.vel[1], V3::zeros(), "apart before the growth");
    for _ in 0..n {
        wet.capture_on(&mut dem, 0, V3::zeros());
    }
    dem.particles_changed(true);
    wet.fit_skin(&mut dem, 0.0).unwrap();
    let p = &dem.p;
    let m_w = n as f64 * wet.drops.mass();
    assert!((p.mass[0] - (m0 + m_w)).abs() <= 1e-15 * p.mass[0], "mass {} vs {}", p.mass[0], m0 + m_w);
    let v_now = 4.0 / 3.0 * PI * p.radius[0].powi(3);
    let v_want = 4.0 / 3.0 * PI * r0.powi(3) + n as f64 * v_drop;
    assert!((v_now - v_want).abs() <= 1e-14 * v_want, "volume {v_now} vs {v_want}");
    assert!((p.inv_inertia[0] * 0.4 * p.mass[0] * p.radius[0].powi(2) - 1.0).abs() <= 1e-14);
    assert_eq!((p.radius[1], p.mass[1]), (r0, m0), "the other bead is unchanged");
    // Now overlapping by half the growth: one step of the linear spring
    // (at rest, no damping force) pushes both apart with k_n delta.
    let (m_a, dt) = (p.mass[0], dem.dt);
    dem.step().unwrap();
    let f = 1.0e4 * gap;
    let (va, vb) = (dem.p.vel[0].x, dem.p.vel[1].x);
    assert!((vb - f * dt / m0).abs() <= 1e-9 * f * dt / m0, "pushed with {} N, expected {f}", vb * m0 / dt);
    assert!((va + f * dt / m_a).abs() <= 1e-9 * f * dt / m_a, "grown bead: {} N", -va * m_a / dt);
    // Without growth the same water leaves the radius and the gap.
    let (mut dem, mut wet) = growth_pair(gap, false);
    for _ in 0..n {
        wet.capture_on(&mut dem, 0, V3::zeros());
    }
    dem.particles_changed(false);
    dem.step().unwrap();
    assert_eq!((dem.p.radius[0], dem.p.vel[1]), (r0, V3::zeros()));
}

#[test]
fn a_particle_outgrowing_the_neighbour_list_stops_the_run() {
    // A dense lattice, so that the list's cells are the design diameter
    // plus the skin (1.2 d), not wider.
    let mut p = Particles::default();
    for k in 0..10 {
        for j in 0..10 {
            for i in 0..10 {
                p.push(0, D / 2.0, RHO, V3::new(0.003 + 0.0044 * i as f64, 0.003 + 0.0044 * j as f64, 0.003 + 0.0044 * k as f64), V3::zeros());
            }
        }
    }
    let lo = V3::zeros();
    let hi = V3::repeat(0.046);
    let law = law(0.9);
    let mut dem = probe::system(p, vec![], &law, &law, V3::zeros(), 1.3e-5, Integrator::SymplecticEuler, lo, hi);
    let mut par = params(RestitutionModel::Constant, true, false);
    par.volume_growth = true;
    let mut wet = stage(&dem, par, 300.0);
    wet.drops.d = 1.9e-3;
    spoutlab::wet::build::install(&mut wet, &mut dem, 0.9);
    dem.step().unwrap();
    let (skin, cell) = (dem.nl.skin, dem.nl.cell_size());
    assert!((skin - 0.2 * D).abs() < 1e-15 && (cell - 1.2 * D).abs() < 1e-12 * D, "skin {skin}, cell {cell}");
    let limit = cell - 0.25 * skin;
    let i = 300;
    let mut captured = 0;
    loop {
        wet.capture_on(&mut dem, i, V3::zeros());
        captured += 1;
        let d = 2.0 * dem.p.radius[i];
        match wet.fit_skin(&mut dem, 0.0) {
            Ok(()) => {
                assert!(d <= limit, "{d} m passed, limit {limit} m");
                // The skin narrows so that d + skin still fits a cell.
                assert_eq!(dem.nl.skin, skin.min(cell - d));
                assert!(d + dem.nl.skin <= cell * (1.0 + 1e-15));
            }
            Err(e) => {
                assert!(d > limit, "{d} m refused, limit {limit} m");
                let e = e.to_string();
                assert!(e.contains("particle 300") && e.contains("neighbour list") && e.contains("skin_over_d"), "{e}");
                break;
            }
        }
        assert!(captured < 100, "never refused");
    }
    // Grown by more than 0.15 d: several droplets of 1.9 mm were needed.
    assert!(captured > 3, "{captured}");
}

/// truth.h5 of a wet run: `/wet` holds the report's series, every particle
/// snapshot its moisture contents (the last one the final state's), and the
/// XDMF sidecar lists them.
fn wet_truth_matches_the_report(dir: &Path, r: &serde_json::Value) {
    let f = hdf5::File::open(dir.join("truth.h5")).unwrap();
    let series = |name: &str| f.dataset(&format!("wet/{name}")).unwrap().read_raw::<f64>().unwrap();
    let json = |key: &str| r["wet"]["series"][key].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect::<Vec<f64>>();
    for (h5, key) in [("time_s", "t_s"), ("mean_e_n", "mean_e_n"), ("mean_x_w", "mean_x_w"), ("bed_height", "bed_height_m")] {
        assert_eq!(series(h5), json(key), "/wet/{h5}");
    }
    assert!(series("time_s").len() >= 13, "0.03 s every 0.0023 s");
    let snaps = f.dataset("particles/time_s").unwrap().read_raw::<f64>().unwrap();
    let last = format!("particles/snap_{:06}/moisture", snaps.len() - 1);
    let x: Vec<f64> = f.dataset(&last).unwrap().read_raw::<f64>().unwrap();
    assert_eq!(x.len(), 600);
    assert!(x.iter().all(|v| (0.0..1.0).contains(v)) && x.iter().any(|v| *v > 0.0));
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let want = r["wet"]["final_mean_x_w"].as_f64().unwrap();
    assert!((mean - want).abs() <= 1e-12 * want, "snapshot mean X_w {mean} vs report {want}");
    let xmf = std::fs::read_to_string(dir.join("truth.xmf")).unwrap();
    assert_eq!(xmf.matches("Attribute Name=\"moisture\"").count(), snaps.len(), "one moisture field per snapshot");
}

/// report.json "wet.stages": three equal windows of [analysis.start_s,
/// time.end_s] = [0.004, 0.03] s holding every series sample after the
/// start once; the bed height's mean and RMS of the middle one recomputed
/// here from the series; the pressure drop's from the gas series.
fn stages_split_the_series(r: &serde_json::Value) {
    let st = r["wet"]["stages"].as_array().unwrap();
    assert_eq!(st.len(), 3);
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    assert!((f(&st[0], "from_s") - 0.004).abs() < 1e-15 && (f(&st[2], "to_s") - 0.03).abs() < 1e-15);
    let t: Vec<f64> = r["wet"]["series"]["t_s"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let h: Vec<f64> = r["wet"]["series"]["bed_height_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let after = t.iter().filter(|&&x| x >= 0.004 - 1e-12).count();
    assert_eq!(st.iter().map(|s| s["samples"].as_u64().unwrap() as usize).sum::<usize>(), after);
    let (a, b) = (f(&st[1], "from_s"), f(&st[1], "to_s"));
    assert!((a - (0.004 + 0.026 / 3.0)).abs() < 1e-15 && (b - (0.004 + 0.052 / 3.0)).abs() < 1e-15);
    let sel: Vec<f64> = t.iter().zip(&h).filter(|(t, _)| **t >= a && **t < b).map(|(_, h)| *h).collect();
    assert!(sel.len() >= 3, "{sel:?}");
    let m = sel.iter().sum::<f64>() / sel.len() as f64;
    let rms = (sel.iter().map(|x| (x - m).powi(2)).sum::<f64>() / sel.len() as f64).sqrt();
    assert!((f(&st[1], "bed_height_mean_m") - m).abs() <= 1e-12 * m && (f(&st[1], "bed_height_rms_m") - rms).abs() <= 1e-9 * m, "{} vs {m}, {rms}", st[1]);
    assert!(rms > 0.0, "the bed moves");
    for s in st {
        assert!(s["pressure_samples"].as_u64().unwrap() > 0 && f(s, "pressure_drop_mean_pa") > 0.0, "{s}");
    }
}

/// The growth guard through the binary: a dense small bed sprayed with
/// large droplets (1.5 mm on 3 mm beads) and volume growth stops with exit
/// status 1 and the neighbour-list diagnosis, before any output is written
/// as finished (no report.json).
#[test]
fn the_binary_stops_with_exit_1_when_a_particle_outgrows_the_list() {
    let d = std::env::temp_dir().join(format!("spoutlab-wet-grow-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let walls = r#""x-", "x+", "y-", "y+", "z-", "z+""#;
    // 600 beads filling a short box, so that the list's cells are no wider
    // than the bed needs; a slow spout, and the overlap guard widened, so
    // that the growth (not the impacts) is what stops the run.
    let case = format!("seed = 5\n{}", glass_header("wet_grow", [0.045, 0.012, 0.08], walls, 3e-3, 1e4, 0.1))
        + r#"[[placement]]
species = "glass"
count = 600
method = "lattice"
region_max_m = [0.045, 0.012, 0.06]
[time]
dt_coll_s = 1.0e-5
end_s = 0.03
[guard]
max_overlap_over_d = 0.3
[gas]
cells = [9, 2, 16]
dt_flow_s = 1.0e-4
background_velocity_m_s = 1.0
[[gas.inlet]]
name = "spout"
min_m = [0.0175, 0.0]
max_m = [0.0275, 0.012]
velocity_m_s = 4.0
[wet]
volume_growth = true
[wet.droplets]
inlet = "spout"
rate_per_s = 2.0e5
diameter_m = 1.5e-3
"#;
    let file = d.join("wet_grow.toml");
    std::fs::write(&file, case).unwrap();
    let out = d.join("out");
    let o = run_wet_binary(&file, &out, &[], None);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("has grown by its water") && err.contains("neighbour list covers") && err.contains("skin_over_d"), "{err}");
    assert!(!err.contains("panicked") && !err.contains("NaN"), "{err}");
    assert!(!out.join("report.json").exists());
    let _ = std::fs::remove_dir_all(&d);
}
