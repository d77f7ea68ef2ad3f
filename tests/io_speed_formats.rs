//! Instrument bulk I/O (docs/interface.md, "Bulk outputs"): binary outputs
//! chosen by extension hold the numbers of the CSV they replace (ECT image
//! series as `.npy` / `.h5`, PEPT locations as `.npy` / `.h5`), the fast
//! LoR reader gives the same lines as the row-by-row reader, and bad LoR
//! files still stop with `FILE: line N, column C: PROBLEM`, exit 2.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use spoutlab::instruments::ect::sensor::Sensor;
use spoutlab::instruments::pept::lor::{read_lors, TimeUnit};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn spoutlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spoutlab")).args(args).current_dir(repo()).output().expect("spoutlab runs")
}

fn ok(args: &[&str]) {
    let o = spoutlab(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn npy(path: &Path) -> (Vec<u64>, Vec<f64>) {
    let bytes = std::fs::read(path).unwrap();
    let f = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = f.shape().to_vec();
    (shape, f.into_vec::<f64>().unwrap())
}

/// One line of IMAGE.csv: label, row, col and the two value fields as text.
type ImageLine = (String, usize, usize, String, String);

fn image_csv(path: &Path) -> Vec<ImageLine> {
    let mut r = csv::Reader::from_path(path).unwrap();
    assert_eq!(r.headers().unwrap(), vec!["label", "row", "col", "eps_p", "k_norm"]);
    r.records().map(|rec| rec.unwrap()).map(|f| (f[0].to_string(), f[1].parse().unwrap(), f[2].parse().unwrap(), f[3].to_string(), f[4].to_string())).collect()
}

#[test]
fn ect_image_series_as_npy_and_h5_hold_the_csv_numbers() {
    let d = tempfile::tempdir().unwrap();
    let sensor = repo().join("instruments/ect_seed.toml");
    let cache = repo().join("calibration");
    let caps = d.path().join("caps.csv");
    ok(&["ect", "phantoms", "--sensor", s(&sensor), "--out", s(&caps), "--noise", "0.004", "--seed", "7"]);
    let mut outs = Vec::new();
    for ext in ["csv", "npy", "h5"] {
        let out = d.path().join(format!("image.{ext}"));
        ok(&["ect", "reconstruct", s(&caps), "--sensor", s(&sensor), "--cache-dir", s(&cache), "--out", s(&out), "--iterations", "37"]);
        outs.push(out);
    }
    let lines = image_csv(&outs[0]);
    let sen = Sensor::load(&sensor).unwrap();
    let n = sen.pixels;
    let mut labels: Vec<String> = lines.iter().map(|l| l.0.clone()).collect();
    labels.dedup();
    let frames = labels.len();
    assert!(frames >= 3 && lines.len().is_multiple_of(frames), "{} lines for {frames} frames", lines.len());
    let per_frame = lines.len() / frames;

    // .npy: eps_p and k_norm stacks (frames, n, n), labels beside them.
    let (shape, eps) = npy(&outs[1]);
    assert_eq!(shape, vec![frames as u64, n as u64, n as u64]);
    let (shape_k, k) = npy(&d.path().join("image_k_norm.npy"));
    assert_eq!(shape_k, shape);
    let npy_labels: Vec<String> = csv::Reader::from_path(d.path().join("image_labels.csv")).unwrap().records().map(|r| r.unwrap()[1].to_string()).collect();
    assert_eq!(npy_labels, labels);

    // .h5: the same stacks, labels and the geometry.
    let f = hdf5::File::open(&outs[2]).unwrap();
    let h_eps = f.dataset("eps_p").unwrap().read_raw::<f64>().unwrap();
    let h_k = f.dataset("k_norm").unwrap().read_raw::<f64>().unwrap();
    assert_eq!(f.dataset("eps_p").unwrap().shape(), vec![frames, n, n]);
    let h_labels: Vec<String> = f.dataset("labels").unwrap().read_raw::<hdf5::types::VarLenUnicode>().unwrap().iter().map(|s| s.to_string()).collect();
    assert_eq!(h_labels, labels);
    let h = 2.0 * sen.inner_radius_m / n as f64;
    assert_eq!(f.attr("pixel_size_m").unwrap().read_scalar::<f64>().unwrap(), h);
    assert_eq!(f.attr("origin_m").unwrap().read_raw::<f64>().unwrap(), vec![-sen.inner_radius_m; 2]);
    let x_m = f.dataset("x_m").unwrap().read_raw::<f64>().unwrap();
    assert!((x_m[3] - (-sen.inner_radius_m + 3.5 * h)).abs() < 1e-15);
    let active = f.dataset("active").unwrap().read_raw::<u8>().unwrap();
    assert_eq!(active.iter().filter(|&&a| a == 1).count(), per_frame, "active pixels = CSV lines per frame");

    // Every CSV line is the binary value printed with 6 decimals; every
    // pixel not in the CSV is NaN.
    let mut listed = vec![false; frames * n * n];
    for (i, (label, row, col, e, kk)) in lines.iter().enumerate() {
        let j = i / per_frame;
        assert_eq!(label, &labels[j]);
        let p = j * n * n + row * n + col;
        listed[p] = true;
        assert_eq!(&format!("{:.6}", eps[p]), e, "npy eps_p, line {}", i + 2);
        assert_eq!(&format!("{:.6}", k[p]), kk, "npy k_norm, line {}", i + 2);
        assert_eq!(h_eps[p].to_bits(), eps[p].to_bits());
        assert_eq!(h_k[p].to_bits(), k[p].to_bits());
    }
    assert!(listed.iter().zip(&eps).all(|(&l, v)| l || v.is_nan()));
    assert!(listed.iter().zip(&h_k).all(|(&l, v)| l || v.is_nan()));
}

/// Lines of response through a tracer moving on a circle of 40 mm radius
/// (ms, mm), heads at y = -300 and +300 mm, seeded.
fn lor_text(lines: usize, seed: u64, sep: &str, eol: &str) -> String {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut out = format!("t_ms{sep}x1_mm{sep}y1_mm{sep}z1_mm{sep}x2_mm{sep}y2_mm{sep}z2_mm{eol}");
    let mut t = 0.0;
    for _ in 0..lines {
        t += rng.random_range(0.01..0.09);
        let a = t * 1e-3 * std::f64::consts::TAU;
        let p = [40.0 * a.cos() + rng.random_range(-0.7..0.7), rng.random_range(-0.7..0.7), 40.0 * a.sin() + rng.random_range(-0.7..0.7)];
        let (dx, dz) = (rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6));
        let h1 = [p[0] - 300.0 * dx, -300.0, p[2] - 300.0 * dz];
        let h2 = [p[0] + 300.0 * dx, 300.0, p[2] + 300.0 * dz];
        out += &format!("{t:.5}{sep}{:.4}{sep}{}{sep}{:.4e}{sep}{:.4}{sep}{}{sep}{:.6}{eol}", h1[0], h1[1], h1[2], h2[0], h2[1], h2[2]);
    }
    out
}

#[test]
fn fast_and_row_by_row_lor_readers_agree() {
    let d = tempfile::tempdir().unwrap();
    let plain = d.path().join("plain.csv");
    std::fs::write(&plain, lor_text(30_000, 3, ",", "\n")).unwrap();
    let a = read_lors(&plain, TimeUnit::Auto).unwrap();
    assert_eq!(a.len(), 30_000);
    // The same lines blank separated with CRLF ends (fast reader), and with
    // a comment line, which only the row-by-row reader takes.
    let blanks = d.path().join("blanks.txt");
    std::fs::write(&blanks, lor_text(30_000, 3, "  ", "\r\n")).unwrap();
    let commented = d.path().join("commented.csv");
    std::fs::write(&commented, format!("# exported by a test\n{}", lor_text(30_000, 3, ",", "\n"))).unwrap();
    for p in [&blanks, &commented] {
        let b = read_lors(p, TimeUnit::Auto).unwrap();
        assert_eq!(b.len(), a.len());
        assert!(a.iter().zip(&b).all(|(x, y)| x == y), "{}", p.display());
    }
}

/// A change to one line of a file.
type LineEdit = dyn Fn(&str) -> String;

#[test]
fn bad_lor_files_name_the_line_and_column_with_exit_2() {
    let d = tempfile::tempdir().unwrap();
    let text = lor_text(12_000, 5, ",", "\n");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let out = d.path().join("loc.csv");
    let cases: [(usize, &LineEdit, &str); 3] = [
        (9_876, &|l: &str| l.replacen(",", ",x", 3).replacen(",x", ",", 2), "line 9876, column 4 (z1_mm): `x"),
        (11_001, &|l: &str| format!("1{l}"), "goes backwards"),
        (7_777, &|l: &str| l.rsplitn(2, ',').last().unwrap().to_string(), "line 7777: expected 7 columns, found 6"),
    ];
    for (line, edit, want) in cases {
        let keep = lines[line - 1].clone();
        lines[line - 1] = edit(&keep);
        let p = d.path().join("bad.csv");
        std::fs::write(&p, lines.join("\n")).unwrap();
        lines[line - 1] = keep;
        let o = spoutlab(&["pept", "locate", s(&p), "--out", s(&out)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("bad.csv: ") && err.contains(want), "expected `{want}`: {err}");
    }
}

#[test]
fn pept_locations_as_npy_and_h5_hold_the_csv_numbers() {
    let d = tempfile::tempdir().unwrap();
    let lors = d.path().join("lors.csv");
    std::fs::write(&lors, lor_text(20_000, 11, ",", "\n")).unwrap();
    let mut outs = Vec::new();
    for ext in ["csv", "npy", "h5"] {
        let out = d.path().join(format!("loc.{ext}"));
        ok(&["pept", "locate", s(&lors), "--out", s(&out), "--sample", "150", "--threads", "2"]);
        outs.push(out);
    }
    let mut r = csv::Reader::from_path(&outs[0]).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 20_000 / 150);
    let (shape, v) = npy(&outs[1]);
    assert_eq!(shape, vec![rows.len() as u64, 9]);
    let f = hdf5::File::open(&outs[2]).unwrap();
    for (c, name) in header.iter().enumerate() {
        let col: Vec<f64> = f.dataset(name).unwrap().read_raw::<f64>().unwrap();
        for (i, rec) in rows.iter().enumerate() {
            let text = &rec[c];
            let printed = if name == "n_used" || name == "valid" { format!("{}", v[i * 9 + c]) } else { format!("{:.4}", v[i * 9 + c]) };
            assert_eq!(printed, text, "npy {name}, location {i}");
            assert_eq!(col[i].to_bits(), v[i * 9 + c].to_bits(), "h5 {name}, location {i}");
        }
    }
    assert!(f.dataset("t_ms").unwrap().attr("units").is_ok());
}
