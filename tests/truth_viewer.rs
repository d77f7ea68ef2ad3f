//! A run's files describe themselves: `report.json` says what produced it,
//! `truth.h5` holds the resolved case, axes, units and the domain mask with
//! chunked, compressed datasets, and `truth.xmf` points at every snapshot
//! with the shapes the file has (ParaView's reader is exercised in
//! `tests/python/test_truth_xdmf.py`).

use spoutlab::run::{run, RunOptions};
use std::path::{Path, PathBuf};

fn case_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/viewer_round.toml")
}

/// The viewer case run once into `dir`, with one `--set` override and a seed.
fn run_viewer_case(dir: &Path) -> spoutlab::run::RunResult {
    let opts = RunOptions {
        case_path: case_path(),
        out: Some(dir.to_path_buf()),
        threads: Some(1),
        seed: Some(11),
        overrides: vec!["contact.pp.e_n=0.8".into()],
        quiet: true,
        ..Default::default()
    };
    run(&opts).expect("viewer case runs")
}

/// Cells of the (nx, ny) = (9, 9) layer over a 0.06 m square whose centre
/// lies inside the inscribed circle, counted independently of the grid.
fn cells_inside_circle(n: usize, d: f64) -> usize {
    let (h, r) = (d / n as f64, d / 2.0);
    (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .filter(|&(i, j)| {
            let (x, y) = ((i as f64 + 0.5) * h - r, (j as f64 + 0.5) * h - r);
            x * x + y * y <= r * r
        })
        .count()
}

#[test]
fn a_run_is_self_describing_and_viewer_ready() {
    let tmp = tempfile::tempdir().unwrap();
    let res = run_viewer_case(tmp.path());
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(tmp.path().join("report.json")).unwrap()).unwrap();

    // Provenance: the overrides in order, the resolved case after them,
    // a UTC start time, integer counts.
    assert_eq!(report["overrides"], serde_json::json!(["contact.pp.e_n=0.8", "seed=11"]));
    assert_eq!(report["resolved_case"]["contact"]["pp"]["e_n"], serde_json::json!(0.8));
    assert_eq!(report["resolved_case"]["seed"], serde_json::json!(11));
    assert_eq!(report["seed"], serde_json::json!(11));
    let started = report["started_at"].as_str().unwrap();
    assert!(started.len() == 20 && started.ends_with('Z') && &started[10..11] == "T", "{started}");
    assert!(report["dem"]["particles"].is_u64() && report["dem"]["collision_steps"].is_u64());
    assert!(report["case_file"].as_str().unwrap().ends_with("viewer_round.toml"));

    let file = hdf5::File::open(tmp.path().join("truth.h5")).unwrap();
    // The resolved case inside the truth is the report's.
    let text: hdf5::types::VarLenUnicode = file.dataset("resolved_case").unwrap().read_scalar().unwrap();
    let inside_case: serde_json::Value = serde_json::from_str(text.as_str()).unwrap();
    assert_eq!(inside_case, report["resolved_case"]);

    // The mask: every layer has the cells whose centre is inside the circle.
    let inside: Vec<u8> = file.dataset("gas/inside").unwrap().read_raw().unwrap();
    assert_eq!(inside.len(), 9 * 9 * 45);
    let per_layer = cells_inside_circle(9, 0.06);
    assert_eq!(inside.iter().map(|&v| v as usize).sum::<usize>(), 45 * per_layer);
    assert!(per_layer < 81 && per_layer > 45, "pi/4 of the square: {per_layer}");

    // Chunked, compressed, with axes and units.
    let eps = file.dataset("gas/snap_000000/eps_f").unwrap();
    assert!(eps.chunk().is_some() && eps.is_chunked());
    assert!(eps.filters().iter().any(|f| matches!(f, hdf5::filters::Filter::Deflate(_))), "{:?}", eps.filters());
    let axes: hdf5::types::VarLenUnicode = eps.attr("axes").unwrap().read_scalar().unwrap();
    assert_eq!(axes.as_str(), "z, y, x");
    assert_eq!(eps.shape(), vec![45, 9, 9]);
    let pos = file.dataset("particles/snap_000001/position").unwrap();
    assert!(pos.is_chunked() && pos.shape() == vec![res.dem.p.len(), 3]);

    // The sidecar: one time per snapshot of each collection, every path
    // it names exists with the dimensions it states.
    let times: Vec<f64> = file.dataset("particles/time_s").unwrap().read_raw().unwrap();
    let gas_times: Vec<f64> = file.dataset("gas/time_s").unwrap().read_raw().unwrap();
    assert_eq!(times.len(), 4, "t = 0, 2 snapshots, the end: {times:?}");
    let xmf = std::fs::read_to_string(tmp.path().join("truth.xmf")).unwrap();
    assert_eq!(xmf.matches("<Time ").count(), times.len() + gas_times.len());
    let mut items = 0;
    for chunk in xmf.split("<DataItem ").skip(1) {
        if !chunk.contains("Format=\"HDF\"") {
            continue;
        }
        let dims: Vec<usize> = chunk.split('"').nth(1).unwrap().split(' ').map(|d| d.parse().unwrap()).collect();
        let path = chunk.split("truth.h5:").nth(1).unwrap().split('<').next().unwrap();
        assert_eq!(file.dataset(path).unwrap_or_else(|_| panic!("{path} missing")).shape(), dims, "{path}");
        items += 1;
    }
    assert_eq!(items, 5 * times.len() + 4 * gas_times.len());
}
