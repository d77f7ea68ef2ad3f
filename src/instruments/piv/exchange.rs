//! PIV vectors in exchange formats (docs/piv.md, "Files"): beside each
//! `vectors/pair_NNN.csv` (px), the same vectors in physical units
//! (`pair_NNN_m_s.csv`), in OpenPIV's text layout (`pair_NNN.openpiv.txt`)
//! and a JSON sidecar (`pair_NNN.json`) with the frame interval, the scale
//! and the mapping from pixels to the bed.
//!
//! Mapping (the inverse of the camera's projection, `camera::CameraDef`):
//! a window centre (x_px, y_px) (pixel-centre convention, y down) lies at
//! x = x0 + (x_px + 0.5) / M, z = z0 + H / M - (y_px + 0.5) / M (m, z up,
//! M px/m, (x0, z0) the lower-left corner of the field of view, H the image
//! height px); a displacement (dx, dy) px over the frame interval dt s is
//! the velocity u = dx / (M dt), w = -dy / (M dt) (m/s).

use super::camera::CameraDef;
use crate::io::atomic::write_atomic;
use crate::io::table::{fmt::Fixed, TableWriter};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// Scale and timing of a frame pair: what turns px into m and m/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhysicalScale {
    /// Magnification M, px/m.
    pub px_per_m: f64,
    /// Time between frame A and frame B, s.
    pub frame_interval_s: f64,
    /// Lower-left corner (x0, z0) of the field of view, m.
    pub fov_origin_m: [f64; 2],
    /// Image height H, px.
    pub height_px: usize,
}

impl PhysicalScale {
    /// The scale of a camera for frames `frame_interval_s` apart.
    pub fn of_camera(cam: &CameraDef, frame_interval_s: f64) -> Self {
        PhysicalScale { px_per_m: cam.magnification_px_per_m, frame_interval_s, fov_origin_m: cam.fov_origin_m, height_px: cam.height_px }
    }

    /// Window centre (px) -> (x, z), m.
    pub fn position_m(&self, x_px: f64, y_px: f64) -> (f64, f64) {
        let m = self.px_per_m;
        (self.fov_origin_m[0] + (x_px + 0.5) / m, self.fov_origin_m[1] + (self.height_px as f64 - y_px - 0.5) / m)
    }

    /// Displacement (px per pair) -> velocity (u, w), m/s.
    pub fn velocity_m_s(&self, dx_px: f64, dy_px: f64) -> (f64, f64) {
        let s = self.px_per_m * self.frame_interval_s;
        // + 0.0: no negative zero in the files
        (dx_px / s + 0.0, -dy_px / s + 0.0)
    }
}

/// Vectors in px as slices of one length (a `VectorField`'s or any algorithm's).
#[derive(Debug, Clone, Copy)]
pub struct PixelVectors<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub u: &'a [f64],
    pub v: &'a [f64],
    pub valid: &'a [bool],
}

impl<'a> PixelVectors<'a> {
    pub fn of(vf: &'a super::vectors::VectorField) -> Self {
        PixelVectors { x: &vf.x, y: &vf.y, u: &vf.u, v: &vf.v, valid: &vf.valid }
    }

    fn len(&self) -> usize {
        self.x.len()
    }
}

/// One line of `pair_NNN_m_s.csv`.
#[derive(Serialize)]
struct PhysicalRow {
    x_m: Fixed<6>,
    z_m: Fixed<6>,
    u_m_s: Fixed<6>,
    w_m_s: Fixed<6>,
    valid: u8,
}

/// `x_m,z_m,u_m_s,w_m_s,valid`: window centres in the bed frame (m, z up)
/// and velocities (m/s), 6 decimals.
pub fn write_physical_csv(path: &Path, vec: PixelVectors, s: &PhysicalScale) -> Result<()> {
    let mut t = TableWriter::create(path)?;
    for k in 0..vec.len() {
        let (x, z) = s.position_m(vec.x[k], vec.y[k]);
        let (u, w) = s.velocity_m_s(vec.u[k], vec.v[k]);
        t.row(&PhysicalRow { x_m: Fixed(x), z_m: Fixed(z), u_m_s: Fixed(u), w_m_s: Fixed(w), valid: vec.valid[k] as u8 })?;
    }
    t.finish()
}

/// A number as C's and numpy's `%.4e` print it (`1.2345e-03`).
fn e4(v: f64) -> String {
    let s = format!("{v:.4e}");
    match s.split_once('e') {
        Some((mant, exp)) => {
            let (sign, digits) = exp.strip_prefix('-').map_or(("+", exp), |d| ("-", d));
            format!("{mant}e{sign}{digits:0>2}")
        }
        None => s,
    }
}

/// OpenPIV's text layout (what `openpiv.tools.save` writes and
/// `openpiv.tools.display_vector_field` reads): a header line `# x y u v
/// flags mask` and one tab-separated line per vector, every value in
/// `%.4e`; x, y in m with y up and u, v in m/s (OpenPIV's physical
/// convention after `transform_coordinates` and scaling; here y is the
/// bed's z), flags 0 for a valid vector and 1 for a replaced one, mask 0
/// (no window is masked). Not a CSV table: the layout is OpenPIV's.
pub fn write_openpiv(path: &Path, vec: PixelVectors, s: &PhysicalScale) -> Result<()> {
    let mut text = String::from("# x\ty\tu\tv\tflags\tmask\n");
    for k in 0..vec.len() {
        let (x, z) = s.position_m(vec.x[k], vec.y[k]);
        let (u, w) = s.velocity_m_s(vec.u[k], vec.v[k]);
        let flag = if vec.valid[k] { 0.0 } else { 1.0 };
        let cols = [x, z, u, w, flag, 0.0].map(e4);
        text.push_str(&cols.join("\t"));
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())
}

/// The JSON sidecar of a pair's vector files.
#[derive(Serialize)]
struct Sidecar<'a> {
    /// Simulated (or acquisition) time of frame A, s, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    time_s: Option<f64>,
    frame_interval_s: f64,
    px_per_m: f64,
    m_per_px: f64,
    fov_origin_m: [f64; 2],
    height_px: usize,
    vectors: usize,
    files: [&'a str; 3],
    columns: serde_json::Value,
    mapping: &'static str,
}

/// Write `STEM.csv`'s companions: `STEM_m_s.csv`, `STEM.openpiv.txt` and
/// `STEM.json` in `dir`.
pub fn write_pair(dir: &Path, stem: &str, vec: PixelVectors, s: &PhysicalScale, time_s: Option<f64>) -> Result<()> {
    let (csv, txt) = (format!("{stem}_m_s.csv"), format!("{stem}.openpiv.txt"));
    write_physical_csv(&dir.join(&csv), vec, s)?;
    write_openpiv(&dir.join(&txt), vec, s)?;
    let px = format!("{stem}.csv");
    let side = Sidecar {
        time_s,
        frame_interval_s: s.frame_interval_s,
        px_per_m: s.px_per_m,
        m_per_px: 1.0 / s.px_per_m,
        fov_origin_m: s.fov_origin_m,
        height_px: s.height_px,
        vectors: vec.len(),
        files: [&px, &csv, &txt],
        columns: serde_json::json!({
            px.as_str(): ["x_px", "y_px", "dx_px", "dy_px", "valid"],
            csv.as_str(): ["x_m", "z_m", "u_m_s", "w_m_s", "valid"],
            txt.as_str(): ["x (m)", "y (m, = z, up)", "u (m/s)", "v (m/s, up)", "flags (0 valid, 1 replaced)", "mask (0)"],
        }),
        mapping: "x = x0 + (x_px + 0.5) / M; z = z0 + (H - y_px - 0.5) / M; u = dx_px / (M dt); w = -dy_px / (M dt)",
    };
    write_atomic(&dir.join(format!("{stem}.json")), serde_json::to_string_pretty(&side)?.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scale() -> PhysicalScale {
        PhysicalScale { px_per_m: 4000.0, frame_interval_s: 2.5e-4, fov_origin_m: [0.01, 0.02], height_px: 100 }
    }

    #[test]
    fn mapping_inverts_the_camera_projection() {
        let mut cam: CameraDef = toml::from_str(include_str!("../../../instruments/camera_312x1280.toml")).unwrap();
        cam.height_px = 100;
        cam.magnification_px_per_m = 4000.0;
        cam.fov_origin_m = [0.01, 0.02];
        let s = PhysicalScale::of_camera(&cam, 2.5e-4);
        assert_eq!(s, scale());
        for (x, z) in [(0.0137, 0.0311), (0.02, 0.0449)] {
            let (px, py) = cam.project(x, z);
            let (bx, bz) = s.position_m(px, py);
            assert!((bx - x).abs() < 1e-15 && (bz - z).abs() < 1e-15);
        }
        // 2 px right and 1 px down in 0.25 ms at 4000 px/m: 2 m/s right, 1 m/s down
        assert_eq!(s.velocity_m_s(2.0, 1.0), (2.0, -1.0));
    }

    #[test]
    fn numbers_print_like_numpy() {
        assert_eq!(e4(1.23456e-3), "1.2346e-03");
        assert_eq!(e4(-2.0), "-2.0000e+00");
        assert_eq!(e4(0.0), "0.0000e+00");
        assert_eq!(e4(6.02e123), "6.0200e+123");
    }

    #[test]
    fn pair_files_hold_the_vectors_in_every_layout() {
        let d = tempfile::tempdir().unwrap();
        let (x, y, u, v, valid) = ([10.5, 40.0], [20.0, 99.5], [2.0, -0.4], [1.0, 0.0], [true, false]);
        let vec = PixelVectors { x: &x, y: &y, u: &u, v: &v, valid: &valid };
        write_pair(d.path(), "pair_000", vec, &scale(), Some(0.3)).unwrap();
        let csv = std::fs::read_to_string(d.path().join("pair_000_m_s.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "x_m,z_m,u_m_s,w_m_s,valid");
        // x = 0.01 + 11 / 4000, z = 0.02 + (100 - 20.5) / 4000
        assert_eq!(lines[1], "0.012750,0.039875,2.000000,-1.000000,1");
        assert_eq!(lines[2], "0.020125,0.020000,-0.400000,0.000000,0");
        let txt = std::fs::read_to_string(d.path().join("pair_000.openpiv.txt")).unwrap();
        let rows: Vec<&str> = txt.lines().collect();
        assert_eq!(rows[0], "# x\ty\tu\tv\tflags\tmask");
        assert_eq!(rows[1], "1.2750e-02\t3.9875e-02\t2.0000e+00\t-1.0000e+00\t0.0000e+00\t0.0000e+00");
        assert!(rows[2].ends_with("\t1.0000e+00\t0.0000e+00"));
        let side: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.path().join("pair_000.json")).unwrap()).unwrap();
        assert_eq!(side["frame_interval_s"], 2.5e-4);
        assert_eq!(side["m_per_px"], 2.5e-4);
        assert_eq!(side["time_s"], 0.3);
        assert_eq!(side["vectors"], 2);
    }
}
