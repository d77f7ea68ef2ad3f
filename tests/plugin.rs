//! Outside analyses and instruments in a run (`spoutlab::prelude`,
//! `docs/api.md`): an outside analysis gets the raw data the built-in one
//! gets and is scored by the same functions (so one that reproduces the
//! built-in analysis scores exactly as it does, and one that shifts it by a
//! known amount moves the bias by exactly that amount); bad registrations
//! and failing analyses are clear errors; an instrument of a new kind is
//! built from its case table and reported.

use anyhow::Result;
use spoutlab::prelude::*;
use std::path::{Path, PathBuf};

fn case(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn out(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("spoutlab_plugin_{name}_{}", std::process::id()))
}

fn opts(case_rel: &str, name: &str, overrides: &[&str]) -> RunOptions {
    RunOptions {
        case_path: case(case_rel),
        out: Some(out(name)),
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
        force: true,
        quiet: true,
        ..Default::default()
    }
}

fn f(m: &Metrics, k: &str) -> f64 {
    m.get(k).and_then(|v| v.as_f64()).unwrap_or_else(|| panic!("metric {k} missing in {m:?}"))
}

/// The falling column: PEPT (sample 100, f_opt 0.5) and one ECT plane.
const COLUMN: &str = "cases/examples/falling_column.toml";

fn birmingham(raw: &PeptLors) -> Result<Vec<Location>> {
    let o = PeptLocateOpts { sample: raw.sample, overlap: raw.overlap, fopt: spoutlab::instruments::pept::birmingham::Fopt::Fixed(0.5), max_error: None };
    Ok(pept_locate_all(&pept_lines(raw.lors), &o).locations)
}

#[test]
fn pept_and_ect_analyses_see_the_runs_raw_data_and_are_scored_like_the_built_in_ones() {
    let shift_mm = 1.37;
    let mut a = Analyses::new();
    a.add::<Pept>(Named("same", birmingham)).unwrap();
    a.add::<Pept>(Named("shifted", move |raw: &PeptLors| {
        let mut locs = birmingham(raw)?;
        locs.iter_mut().for_each(|l| l.pos[0] += shift_mm * 1e-3);
        Ok(locs)
    }))
    .unwrap();
    a.add::<Ect>(Named("empty_pipe", |raw: &EctPlane| Ok(vec![vec![0.0; raw.sensor.pixels * raw.sensor.pixels]; raw.frames.len()]))).unwrap();
    let r = run_with(&opts(COLUMN, "pept_ect", &[]), &mut a).unwrap();
    let pept = &r.report.instruments["pept"];
    let same = &pept.analyses["same"];
    for (k, v) in same {
        if k != "locations" {
            assert_eq!(Some(v), pept.metrics.get(k), "{k}: the same analysis on the same lines scores the same");
        }
    }
    assert!(f(same, "location_scored") > 10.0, "enough locations to mean something");
    let shifted = &pept.analyses["shifted"];
    let moved = f(shifted, "location_bias_x_mm") - f(same, "location_bias_x_mm");
    assert!((moved - shift_mm).abs() < 1e-9, "a known shift moves the x bias by it: {moved}");
    assert_eq!(f(shifted, "location_bias_y_mm"), f(same, "location_bias_y_mm"));
    assert!(r.out_dir.join("pept/analyses/shifted_locations.csv").is_file());

    let ect = &r.report.instruments["ect"];
    let empty = &ect.analyses["empty_pipe"];
    assert_eq!(f(empty, "plane1_measured_mean_eps_p"), 0.0, "an empty image has no solids");
    assert_eq!(f(empty, "plane1_true_mean_eps_p"), f(&ect.metrics, "plane1_true_mean_eps_p"), "scored against the same truth");
    assert!(f(&ect.metrics, "plane1_true_mean_eps_p") > 0.0, "the beads cross the plane");
    assert_eq!(f(empty, "plane1_frames"), f(&ect.metrics, "plane1_frames"));
    // The report file carries them too, and the summary page shows them.
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(r.out_dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["instruments"]["pept"]["analyses"]["shifted"]["location_bias_x_mm"].as_f64(), Some(f(shifted, "location_bias_x_mm")));
    let html = std::fs::read_to_string(r.out_dir.join("report.html")).unwrap();
    assert!(html.contains("Outside analyses on the same raw data") && html.contains("empty_pipe"));
    let _ = std::fs::remove_dir_all(&r.out_dir);
}

#[test]
fn a_piv_analysis_gets_every_recorded_pair_and_its_truth_on_its_own_grid() {
    // The run's PIV settings made explicit, so the test can reproduce the
    // built-in analysis outside.
    let set = ["instruments.piv.min_window_std=12.5", "instruments.piv.median_threshold=2.0"];
    let settings = PivSettings {
        window: 32,
        overlap: 0.5,
        passes: 3,
        interp: spoutlab::instruments::piv::interp::Interp::Quintic,
        median_threshold: 2.0,
        min_window_std: 12.5,
        ..Default::default()
    };
    let shift_px = 0.29;
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let seen_in = seen.clone();
    let s2 = settings.clone();
    let mut a = Analyses::new();
    a.add::<Piv>(Named("same", move |raw: &PivPair| {
        seen_in.lock().unwrap().push((raw.index, raw.dt_s, raw.a.w, raw.a.h));
        Ok(piv_analyse(raw.a, raw.b, &settings)?)
    }))
    .unwrap();
    a.add::<Piv>(Named("shifted_coarse", move |raw: &PivPair| {
        // Another grid (48 px windows) and a known shift of u.
        let coarse = PivSettings { window: 48, ..s2.clone() };
        let vf = piv_analyse(raw.a, raw.b, &coarse)?;
        let u = vf.u.iter().map(|u| u + shift_px).collect();
        vectors_on_grid(vf.grid.clone(), u, vf.v.clone(), vf.valid.clone())
    }))
    .unwrap();
    let mut o = opts("cases/piv_settling.toml", "piv", &set);
    o.until = Some(0.11);
    let r = run_with(&o, &mut a).unwrap();
    let piv = &r.report.instruments["piv"];
    let pairs = piv.metrics["pairs"].as_u64().unwrap() as usize;
    let seen = seen.lock().unwrap().clone();
    assert_eq!(seen.len(), pairs, "every pair once");
    assert!(pairs >= 2);
    assert!(seen.iter().enumerate().all(|(k, s)| s.0 == k && s.1 > 0.0 && s.2 == 608 && s.3 == 1280), "{seen:?}");
    let same = &piv.analyses["same"];
    for (k, v) in same {
        if !["piv_analysis_s", "piv_vectors_per_s"].contains(&k.as_str()) {
            assert_eq!(Some(v), piv.metrics.get(k), "{k}");
        }
    }
    // The coarse grid has its own truth: another count of vectors, and the
    // shift moves its u bias from that of the unshifted coarse analysis.
    let coarse = &piv.analyses["shifted_coarse"];
    assert!(f(coarse, "piv_vectors") < f(same, "piv_vectors"));
    assert!(r.out_dir.join("piv/analyses/shifted_coarse/pair_001.csv").is_file());
    let mut b = Analyses::new();
    b.add::<Piv>(Named("coarse", move |raw: &PivPair| {
        let coarse = PivSettings {
            window: 48,
            ..PivSettings { min_window_std: 12.5, median_threshold: 2.0, interp: spoutlab::instruments::piv::interp::Interp::Quintic, ..Default::default() }
        };
        Ok(piv_analyse(raw.a, raw.b, &coarse)?)
    }))
    .unwrap();
    let mut o2 = opts("cases/piv_settling.toml", "piv_coarse", &set);
    o2.until = Some(0.11);
    let r2 = run_with(&o2, &mut b).unwrap();
    let unshifted = &r2.report.instruments["piv"].analyses["coarse"];
    let moved = f(coarse, "piv_bias_u_px") - f(unshifted, "piv_bias_u_px");
    assert!((moved - shift_px).abs() < 1e-9, "{moved}");
    for d in [&r.out_dir, &r2.out_dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_registrations_and_failing_analyses_are_clear_errors() {
    let mut a = Analyses::new();
    a.add::<Pept>(Named("x", birmingham)).unwrap();
    let e = a.add::<Pept>(Named("x", birmingham)).unwrap_err().to_string();
    assert!(e.contains("already registered"), "{e}");
    let e = a.add::<Pept>(Named("bad name", birmingham)).unwrap_err().to_string();
    assert!(e.contains("bad name"), "{e}");
    assert!(a.instrument("pept", Box::new(|_: &Path, _: &Case, _: &toml::Value, _: &str| unreachable!())).is_err(), "built-in names are taken");

    // A PIV analysis for a case without PIV.
    let mut a = Analyses::new();
    a.add::<Piv>(Named("mine", |raw: &PivPair| Ok(piv_analyse(raw.a, raw.b, &PivSettings::default())?))).unwrap();
    let e = run_with(&opts(COLUMN, "nopiv", &[]), &mut a).err().unwrap().to_string();
    assert!(e.contains("instruments") && e.contains("piv"), "{e}");

    // An analysis that fails stops the run naming it.
    let mut a = Analyses::new();
    a.add::<Pept>(Named("broken", |_: &PeptLors| anyhow::bail!("no convergence"))).unwrap();
    let e = format!("{:#}", run_with(&opts(COLUMN, "broken", &[]), &mut a).err().unwrap());
    assert!(e.contains("pept analysis `broken`") && e.contains("no convergence"), "{e}");

    // ECT images of the wrong size.
    let mut a = Analyses::new();
    a.add::<Ect>(Named("tiny", |raw: &EctPlane| Ok(vec![vec![0.0; 3]; raw.frames.len()]))).unwrap();
    let e = format!("{:#}", run_with(&opts(COLUMN, "ect_size", &[]), &mut a).err().unwrap());
    assert!(e.contains("tiny") && e.contains("pixels"), "{e}");
    for n in ["nopiv", "broken", "ect_size"] {
        let _ = std::fs::remove_dir_all(out(n));
    }
}

/// A counter of samples: the smallest instrument of a new kind.
struct Counter {
    every_s: f64,
    n: u64,
}

impl Observer for Counter {
    fn name(&self) -> &str {
        "counter"
    }
    fn sample_interval_s(&self) -> f64 {
        self.every_s
    }
    fn sample(&mut self, ctx: &SampleContext) -> Result<()> {
        assert!(ctx.particles.len() == 240);
        self.n += 1;
        Ok(())
    }
}

impl Checkpoint for Counter {
    fn section(&self) -> String {
        "instrument.counter".into()
    }
    fn save(&self, out: &mut Encoder) {
        out.u64(self.n);
    }
    fn restore(&mut self, data: &mut Decoder) -> Result<(), String> {
        self.n = data.u64()?;
        Ok(())
    }
}

impl Instrument for Counter {
    fn finish(&mut self, dir: &Path, _plots: &Path) -> Result<Metrics> {
        std::fs::create_dir_all(dir)?;
        let mut m = Metrics::new();
        m.insert("samples".into(), self.n.into());
        Ok(m)
    }
}

fn counter_factory() -> InstrumentFactory {
    Box::new(|path: &Path, _: &Case, table: &toml::Value, field: &str| {
        let every = table.get("every_s").and_then(toml::Value::as_float).ok_or_else(|| InputError::new(path, format!("{field}.every_s"), "missing"))?;
        Ok(Box::new(Counter { every_s: every, n: 0 }) as Box<dyn Instrument>)
    })
}

#[test]
fn an_instrument_of_a_new_kind_is_built_from_its_table_sampled_and_reported() {
    let dir = out("counter");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(case(COLUMN)).unwrap();
    // Sampled every 0.0125 s over the run's 0.23 s: at 0, 0.0125, ..., 0.225.
    let path = dir.join("case.toml");
    std::fs::write(&path, format!("{text}\n[instruments.counter]\nevery_s = 0.0125\n")).unwrap();
    let base = RunOptions { case_path: path.clone(), out: Some(dir.join("run")), force: true, quiet: true, ..Default::default() };
    // Unknown without registration: the error names what is known.
    let e = run(&base).err().unwrap().to_string();
    assert!(e.contains("unknown instrument `counter`"), "{e}");
    let mut a = Analyses::new();
    a.instrument("counter", counter_factory()).unwrap();
    let r = run_with(&base, &mut a).unwrap();
    assert_eq!(r.report.instruments["counter"].metrics["samples"].as_u64(), Some(19));
    // Its table is checked by its own factory.
    std::fs::write(&path, format!("{text}\n[instruments.counter]\nrate = 3\n")).unwrap();
    let e = run_with(&base, &mut a).err().unwrap().to_string();
    assert!(e.contains("instruments.counter.every_s"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
