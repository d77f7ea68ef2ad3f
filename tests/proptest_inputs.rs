//! Property tests on bad and odd input (`docs/interface.md`, Exit status):
//! random mutations of a valid case file, LoR file, CAPS file, sensor file
//! and image are fed to `check`'s code path and to each analysis reader.
//! Never a panic; bad input is one `InputError` line naming the file; what
//! is accepted holds no NaN; `pept locate` on a mutated LoR file exits 0 or
//! 2 and writes no NaN.

mod common_box;
use common_box::small_box_case;
use proptest::prelude::*;
use spoutlab::error::InputError;
use std::path::{Path, PathBuf};
use std::process::Command;

/// 40 beads for 0.01 s, with a seed, a neighbour skin and an overlap guard.
fn case_text() -> String {
    format!("seed = 3\n{}[neighbor]\nskin_over_d = 0.3\n[guard]\nmax_overlap_over_d = 0.1\n", small_box_case("proptest_probe", 40, 0.01, 0.002))
}

/// Values a careless or hostile user might put anywhere.
const ODD: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e-300",
    "1e-320",
    "18446744073709551616",
    "-9223372036854775809",
    "\"\"",
    "\"..\"",
    "[]",
    "[1.0]",
    "[nan, 0, 0]",
    "true",
    "{}",
    "\"box\"",
    "\"cylinder\"",
    "2",
    "1e9",
    "0.5",
];

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spoutlab-proptest-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A memory budget small enough that an accepted mutation stays cheap.
fn small_budget() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| std::env::set_var(spoutlab::runtime::limits::MEMORY_ENV, "2"));
}

/// An error is one line that starts with the file's name.
fn one_line(e: &InputError, path: &Path) -> Result<(), TestCaseError> {
    let s = e.to_string();
    prop_assert!(!s.contains('\n'), "two lines: {s}");
    prop_assert!(s.starts_with(&path.display().to_string()), "does not name {}: {s}", path.display());
    Ok(())
}

/// Mutate line `k % lines` of `text`: replace its value, delete it,
/// duplicate it, or cut the text there.
fn mutate(text: &str, k: usize, how: u8, odd: usize) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        // An earlier mutation cut everything: nothing left to mutate.
        return String::new();
    }
    let i = k % lines.len();
    match how % 4 {
        0 => {
            if let Some(eq) = lines[i].find('=') {
                lines[i] = format!("{}= {}", &lines[i][..eq], ODD[odd % ODD.len()]);
            }
        }
        1 => {
            lines.remove(i);
        }
        2 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        _ => lines.truncate(i),
    }
    lines.join("\n")
}

proptest! {
    // A fixed seed: the same cases on every run, so a failure reproduces.
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed_1234), ..ProptestConfig::default() })]

    /// `check`'s path: parse, validate, estimate, build every stage and instrument.
    #[test]
    fn mutated_case_files(k in 0usize..64, how in 0u8..4, odd in 0usize..64, k2 in 0usize..64, odd2 in 0usize..64) {
        small_budget();
        let text = mutate(&mutate(&case_text(), k, how, odd), k2, 0, odd2);
        let path = scratch("case").join("case.toml");
        let res = spoutlab::config::parse_case(&path, &text, &[]).and_then(|case| {
            spoutlab::sim::Simulation::build(&path, &case)?;
            spoutlab::instruments::build_all(&path, &case)?;
            Ok(case)
        });
        match res {
            Ok(case) => {
                prop_assert!(case.time.dt_coll_s.is_finite() && case.time.end_s.is_finite());
                prop_assert!(case.name != ".." && !case.name.is_empty());
            }
            Err(e) => one_line(&e, &path)?,
        }
    }

    /// The LoR reader and `pept locate` on mutated files.
    #[test]
    fn mutated_lor_files(seed in 0u64..1000, k in 0usize..400, how in 0u8..4, odd in 0usize..64, col in 0usize..7) {
        let dir = scratch(&format!("lor{seed}-{k}-{how}-{odd}-{col}"));
        let path = dir.join("lors.csv");
        let text = mutate_field(&lor_text(seed), k, how, odd, col);
        std::fs::write(&path, &text).unwrap();
        match spoutlab::instruments::pept::lor::read_lors(&path, spoutlab::instruments::pept::lor::TimeUnit::Ms) {
            Ok(lors) => prop_assert!(lors.iter().all(|l| l.t.is_finite() && l.p1.iter().chain(&l.p2).all(|x| x.is_finite()))),
            Err(e) => one_line(&e, &path)?,
        }
        if k % 4 == 0 {
            let out = dir.join("loc.csv");
            let o = Command::new(env!("CARGO_BIN_EXE_spoutlab"))
                .args(["pept", "locate"]).arg(&path).arg("--out").arg(&out).args(["--sample", "40", "--threads", "1"])
                .output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            prop_assert!(!err.contains("panicked"), "{err}");
            match o.status.code() {
                Some(0) => {
                    let written = std::fs::read_to_string(&out).unwrap().to_lowercase();
                    prop_assert!(!written.contains("nan") && !written.contains("inf"), "NaN written");
                }
                Some(2) => prop_assert_eq!(err.lines().filter(|l| !l.trim().is_empty()).count(), 1, "{}", err),
                c => prop_assert!(false, "exit {:?}: {}", c, err),
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The CAPS reader of ECT.
    #[test]
    fn mutated_caps_files(seed in 0u64..1000, k in 0usize..8, how in 0u8..4, odd in 0usize..64, col in 0usize..70) {
        let path = scratch("caps").join("caps.csv");
        let text = mutate_field(&caps_text(seed), k, how, odd, col);
        match spoutlab::instruments::ect::caps::parse(&path, &text, 12) {
            Ok(c) => prop_assert!(c.frames.iter().flatten().chain(&c.empty).chain(&c.full).all(|x| x.is_finite())),
            Err(e) => one_line(&e, &path)?,
        }
    }

    /// The sensor definition of ECT.
    #[test]
    fn mutated_sensor_files(k in 0usize..64, how in 0u8..4, odd in 0usize..64) {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/instruments/ect_small.toml")).unwrap();
        let path = scratch(&format!("sensor{k}-{how}-{odd}")).join("sensor.toml");
        std::fs::write(&path, mutate(&text, k, how, odd)).unwrap();
        if let Err(e) = spoutlab::instruments::ect::sensor::Sensor::load(&path) {
            one_line(&e, &path)?;
        }
    }

    /// The frame reader of PIV on damaged PNGs.
    #[test]
    fn damaged_images(seed in 0u64..1000, cut in 0usize..400, flip in 0usize..400) {
        let dir = scratch("img");
        let path = dir.join(format!("f{seed}-{cut}-{flip}.png"));
        let mut bytes = png_bytes(seed);
        if flip < bytes.len() {
            bytes[flip] ^= 0x5a;
        }
        bytes.truncate(bytes.len().saturating_sub(cut));
        std::fs::write(&path, &bytes).unwrap();
        match spoutlab::instruments::piv::image::read_grey(&path) {
            Ok(img) => prop_assert!(img.data.iter().all(|x| x.is_finite()) && img.data.len() == img.w * img.h),
            Err(e) => one_line(&e, &path)?,
        }
        let _ = std::fs::remove_file(&path);
    }
}

/// Replace, delete, duplicate or cut field `col` of data row `k`.
fn mutate_field(text: &str, k: usize, how: u8, odd: usize, col: usize) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let i = 1 + k % (lines.len() - 1);
    let mut f: Vec<String> = lines[i].split(',').map(str::to_string).collect();
    let c = col % f.len();
    match how % 4 {
        0 => f[c] = ODD[odd % ODD.len()].trim_matches('"').to_string(),
        1 => {
            f.remove(c);
        }
        2 => f.insert(c, "1.5".into()),
        _ => {
            lines.truncate(i);
            lines.push(f[..c].join(","));
            return lines.join("\n");
        }
    }
    lines[i] = f.join(",");
    lines.join("\n")
}

/// A small LoR file (header t_ms), lines through a slowly moving point.
fn lor_text(seed: u64) -> String {
    let mut s = String::from("t_ms,x1,y1,z1,x2,y2,z2\n");
    let mut r = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut u = || {
        r = r.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (r >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..400 {
        let t = i as f64 * 0.25;
        let (cx, cz) = (10.0 * (t * 0.01).cos(), 5.0 * (t * 0.01).sin());
        let (a, b) = (u() * 100.0 - 50.0, u() * 100.0 - 50.0);
        s.push_str(&format!("{t},{},{},{},{},{},{}\n", cx + a, -300.0, cz + b, cx - a, 300.0, cz - b));
    }
    s
}

/// A CAPS file for 12 electrodes (66 pairs): empty, full, two frames.
fn caps_text(seed: u64) -> String {
    let names = spoutlab::instruments::ect::caps::pair_names(12);
    let mut s = format!("label,{}\n", names.join(","));
    for (label, base) in [("empty", 1.0), ("full", 2.0), ("frame", 1.3), ("frame", 1.6)] {
        let row: Vec<String> = (0..66).map(|k| format!("{:.6}", base + 0.001 * ((k as u64 + seed) % 7) as f64)).collect();
        s.push_str(&format!("{label},{}\n", row.join(",")));
    }
    s
}

/// A 24 x 20 grey PNG.
fn png_bytes(seed: u64) -> Vec<u8> {
    let img = image::GrayImage::from_fn(24, 20, |x, y| image::Luma([((x * 7 + y * 13 + seed as u32) % 251) as u8]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}
