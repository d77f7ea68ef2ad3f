//! Camera definitions (`instruments/camera_*.toml`; docs/piv.md, "Camera
//! emulator"): sensor size, bit depth, frame rate, exposure,
//! magnification, field of view, illumination and noise.
//!
//! Projection: the camera looks through the front wall (y = 0) along +y at
//! the x-z plane; image x = (x - x0) M - 1/2, image y = (z1 - z) M - 1/2
//! with M the magnification (px/m), (x0, z0) the lower-left corner of the
//! field of view (m) and z1 = z0 + H / M (pixel-centre convention).

use crate::error::InputError;
use serde::Deserialize;
use std::path::Path;

/// A camera definition file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDef {
    pub name: String,
    /// Sensor size, px.
    pub width_px: usize,
    pub height_px: usize,
    /// Bit depth (full scale 2^bits - 1 grey levels).
    pub bits: u32,
    /// Frame rate, Hz: the frame separation of a pair is 1 / frame rate.
    pub frame_rate_hz: f64,
    /// Exposure time, s (motion blur with `blur_samples` > 1).
    pub exposure_s: f64,
    /// Magnification M, px/m.
    pub magnification_px_per_m: f64,
    /// Lower-left corner (x0, z0) of the field of view, m.
    pub fov_origin_m: [f64; 2],
    /// Peak brightness of a bead at the front wall, fraction of full scale.
    pub front_brightness: f64,
    /// Brightness of a bead at the back wall relative to the front.
    pub back_brightness: f64,
    /// Linear illumination gradient across x and y (fraction over the frame).
    #[serde(default)]
    pub illumination_gradient: [f64; 2],
    /// Radial fall-off of the illumination (0 = none).
    #[serde(default)]
    pub vignetting: f64,
    /// Background level, fraction of full scale.
    #[serde(default)]
    pub background: f64,
    /// Read noise, grey levels (standard deviation).
    #[serde(default)]
    pub read_noise_dn: f64,
    /// Electrons per grey level for the shot noise (0 = no shot noise).
    #[serde(default)]
    pub gain_e_per_dn: f64,
}

impl CameraDef {
    /// Read and check a definition file.
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read camera definition: {e}")))?;
        let v: toml::Value = toml::from_str(&text).map_err(|e| InputError::new(path, "", e.to_string()))?;
        let c: CameraDef = crate::instruments::parse_table(path, &v, "").map_err(|e| InputError::new(path, e.field.trim_start_matches('.'), e.problem))?;
        c.validate(path)?;
        Ok(c)
    }

    pub fn validate(&self, path: &Path) -> Result<(), InputError> {
        let bad = |f: &str, m: String| Err(InputError::new(path, f, m));
        if !(16..=8192).contains(&self.width_px) || !(16..=8192).contains(&self.height_px) {
            return bad("width_px/height_px", format!("{} x {} must be 16..8192 px", self.width_px, self.height_px));
        }
        if !(8..=16).contains(&self.bits) {
            return bad("bits", format!("{} must be 8..16", self.bits));
        }
        if self.frame_rate_hz.is_nan() || self.frame_rate_hz <= 0.0 {
            return bad("frame_rate_hz", "must be > 0".into());
        }
        if !(self.exposure_s >= 0.0 && self.exposure_s <= 1.0 / self.frame_rate_hz) {
            return bad("exposure_s", format!("{} s must be in [0, 1/frame_rate]", self.exposure_s));
        }
        if self.magnification_px_per_m.is_nan() || self.magnification_px_per_m <= 0.0 {
            return bad("magnification_px_per_m", "must be > 0".into());
        }
        if !(self.front_brightness > 0.0 && self.front_brightness <= 1.0) {
            return bad("front_brightness", "must be in (0, 1]".into());
        }
        if !(self.back_brightness >= 0.0 && self.back_brightness <= 1.0) {
            return bad("back_brightness", "must be in [0, 1]".into());
        }
        if !(self.background >= 0.0 && self.background < 0.5) {
            return bad("background", "must be in [0, 0.5)".into());
        }
        if !(self.read_noise_dn >= 0.0 && self.gain_e_per_dn >= 0.0) {
            return bad("read_noise_dn/gain_e_per_dn", "must be >= 0".into());
        }
        if self.illumination_gradient.iter().any(|g| g.is_nan() || g.abs() >= 1.0) || !(self.vignetting >= 0.0 && self.vignetting < 1.0) {
            return bad("illumination_gradient/vignetting", "must be in (-1, 1) / [0, 1)".into());
        }
        Ok(())
    }

    /// Full scale, grey levels.
    pub fn full_scale(&self) -> f64 {
        ((1u64 << self.bits) - 1) as f64
    }

    /// Frame separation, s (1 / frame rate).
    pub fn dt(&self) -> f64 {
        1.0 / self.frame_rate_hz
    }

    /// Noise standard deviation of a particle-free pixel (background level
    /// only), grey levels: read noise and shot noise (`expose`).
    pub fn background_noise_dn(&self) -> f64 {
        let bg = self.background * self.full_scale();
        let shot = if self.gain_e_per_dn > 0.0 { bg / self.gain_e_per_dn } else { 0.0 };
        (self.read_noise_dn * self.read_noise_dn + shot).sqrt()
    }

    /// (x, z) in m -> image (x, y) in px.
    pub fn project(&self, x: f64, z: f64) -> (f64, f64) {
        let m = self.magnification_px_per_m;
        let z1 = self.fov_origin_m[1] + self.height_px as f64 / m;
        ((x - self.fov_origin_m[0]) * m - 0.5, (z1 - z) * m - 0.5)
    }

    /// Relative illumination at pixel (c, r): 1 + gradient + radial fall-off.
    pub fn illumination(&self, c: usize, r: usize) -> f64 {
        let xn = (c as f64 + 0.5) / self.width_px as f64 - 0.5;
        let yn = (r as f64 + 0.5) / self.height_px as f64 - 0.5;
        (1.0 + self.illumination_gradient[0] * xn * 2.0 * 0.5 + self.illumination_gradient[1] * yn) * (1.0 - self.vignetting * 2.0 * (xn * xn + yn * yn))
    }
}
