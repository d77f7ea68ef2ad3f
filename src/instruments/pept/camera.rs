//! The PEPT camera (docs/pept.md, Emulator): two parallel planar detector
//! heads facing each other across the bed, as defined in
//! `instruments/pept_*.toml`. Frame: y is the axis between the heads, x the
//! head width, z the head height (vertical).

use crate::error::InputError;
use crate::io::lookup;
use serde::Deserialize;
use std::path::Path;

/// The default camera (ADAC Forte style heads), built in so the emulator
/// works from any working directory.
pub const DEFAULT_CAMERA_NAME: &str = "pept_forte";
const DEFAULT_CAMERA_TOML: &str = include_str!("../../../instruments/pept_forte.toml");

/// An instrument definition file `instruments/pept_*.toml`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDef {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Head extent along x, m.
    pub head_width_m: f64,
    /// Head extent along z (vertical), m.
    pub head_height_m: f64,
    /// Distance between the two head faces (along y), m.
    pub separation_m: f64,
    /// Gaussian blur of each recorded hit in the face plane, FWHM, mm.
    pub resolution_fwhm_mm: f64,
    /// Time-stamp resolution, ms (time stamps are rounded to it; 0 = exact).
    #[serde(default)]
    pub time_resolution_ms: f64,
    /// Energy window, keV: a photon Compton-scattered to below the lower edge is rejected.
    pub energy_window_kev: [f64; 2],
    /// Probability that a 511 keV photon reaching a head face is recorded inside the window.
    pub photon_efficiency: f64,
    /// Height of the bed bottom above the heads' lower edge, m (0.10 for `pept_forte`).
    pub bed_bottom_above_lower_edge_m: f64,
}

impl CameraDef {
    pub fn validate(&self, path: &Path) -> Result<(), InputError> {
        let pos = |f: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(InputError::new(path, f, format!("must be a positive finite number, got {v}")))
            }
        };
        pos("head_width_m", self.head_width_m)?;
        pos("head_height_m", self.head_height_m)?;
        pos("separation_m", self.separation_m)?;
        pos("resolution_fwhm_mm", self.resolution_fwhm_mm)?;
        if !(self.time_resolution_ms.is_finite() && self.time_resolution_ms >= 0.0) {
            return Err(InputError::new(path, "time_resolution_ms", "must be >= 0"));
        }
        let [lo, hi] = self.energy_window_kev;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < 511.0 && hi >= 511.0) {
            return Err(InputError::new(path, "energy_window_kev", format!("must be [lo, hi] with 0 < lo < 511 <= hi, got [{lo}, {hi}]")));
        }
        if !(self.photon_efficiency > 0.0 && self.photon_efficiency <= 1.0) {
            return Err(InputError::new(path, "photon_efficiency", format!("must lie in (0, 1], got {}", self.photon_efficiency)));
        }
        if !(self.bed_bottom_above_lower_edge_m.is_finite() && self.bed_bottom_above_lower_edge_m >= 0.0) {
            return Err(InputError::new(path, "bed_bottom_above_lower_edge_m", "must be >= 0"));
        }
        Ok(())
    }
}

/// Resolve a camera by name or path with the crate's one lookup rule
/// ([`crate::io::lookup`]: `instruments/<name>.toml` beside or above the case
/// file, then in the working directory). The built-in default is used when
/// `pept_forte` is not found on disk. A camera that is not found is an error
/// about `field` of the case file (or of the command line without one).
pub fn load_camera(reference: &str, case_path: Option<&Path>, field: &str) -> Result<CameraDef, InputError> {
    let origin = case_path.unwrap_or(Path::new(crate::error::COMMAND_LINE));
    match lookup::require(reference, case_path, origin, field, "PEPT camera") {
        Ok(file) => {
            let text = std::fs::read_to_string(&file).map_err(|e| InputError::new(&file, "", format!("cannot read: {e}")))?;
            parse_camera(&file, &text)
        }
        Err(_) if reference == DEFAULT_CAMERA_NAME => parse_camera(Path::new("<built-in instruments/pept_forte.toml>"), DEFAULT_CAMERA_TOML),
        Err(e) => Err(e),
    }
}

pub fn parse_camera(path: &Path, text: &str) -> Result<CameraDef, InputError> {
    let v: toml::Value = toml::from_str(text).map_err(|e| InputError::new(path, "", e.to_string()))?;
    let def: CameraDef =
        crate::instruments::parse_table(path, &v, "").map_err(|e| InputError::new(path, e.field.trim_start_matches('.').to_string(), e.problem))?;
    def.validate(path)?;
    Ok(def)
}

/// A placed camera, SI units, in the output frame.
#[derive(Debug, Clone)]
pub struct Camera {
    pub def: CameraDef,
    /// Face plane of head 1 (y), m.
    pub y1: f64,
    /// Face plane of head 2 (y), m.
    pub y2: f64,
    pub x_range: [f64; 2],
    pub z_range: [f64; 2],
}

impl Camera {
    /// Place the camera with the centre of its field of view at `centre` (m).
    pub fn centred(def: CameraDef, centre: [f64; 3]) -> Self {
        let (hw, hh, hs) = (def.head_width_m / 2.0, def.head_height_m / 2.0, def.separation_m / 2.0);
        Camera { y1: centre[1] - hs, y2: centre[1] + hs, x_range: [centre[0] - hw, centre[0] + hw], z_range: [centre[2] - hh, centre[2] + hh], def }
    }

    /// Place the camera on a bed: heads centred on (xc, yc), the bed bottom
    /// (z = 0) `bed_bottom_above_lower_edge_m` above the heads' lower edge.
    pub fn on_bed(def: CameraDef, xc: f64, yc: f64) -> Self {
        let zc = -def.bed_bottom_above_lower_edge_m + def.head_height_m / 2.0;
        Camera::centred(def, [xc, yc, zc])
    }

    /// Centre of the field of view, m.
    pub fn centre(&self) -> [f64; 3] {
        [0.5 * (self.x_range[0] + self.x_range[1]), 0.5 * (self.y1 + self.y2), 0.5 * (self.z_range[0] + self.z_range[1])]
    }

    /// Hit blur standard deviation, m.
    pub fn sigma_m(&self) -> f64 {
        self.def.resolution_fwhm_mm * 1e-3 / (8.0 * 2f64.ln()).sqrt()
    }

    /// Where a photon from `src` along `dir` meets a head face, if it does:
    /// head 1 (y = y1) for dir.y < 0, head 2 for dir.y > 0.
    #[inline]
    pub fn hit(&self, src: [f64; 3], dir: [f64; 3]) -> Option<(u8, [f64; 3])> {
        if dir[1].abs() < 1e-12 {
            return None;
        }
        let (head, yf) = if dir[1] < 0.0 { (1u8, self.y1) } else { (2u8, self.y2) };
        let s = (yf - src[1]) / dir[1];
        if s <= 0.0 {
            return None;
        }
        let x = src[0] + s * dir[0];
        let z = src[2] + s * dir[2];
        if x >= self.x_range[0] && x <= self.x_range[1] && z >= self.z_range[0] && z <= self.z_range[1] {
            Some((head, [x, yf, z]))
        } else {
            None
        }
    }

    /// Whether a point lies between the heads, inside their outline.
    pub fn in_view(&self, p: [f64; 3]) -> bool {
        p[1] > self.y1 && p[1] < self.y2 && p[0] >= self.x_range[0] && p[0] <= self.x_range[1] && p[2] >= self.z_range[0] && p[2] <= self.z_range[1]
    }
}
