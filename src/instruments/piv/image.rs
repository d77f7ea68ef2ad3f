//! Grey images for PIV: reading any 8/16-bit grey TIFF/PNG, writing 16-bit
//! TIFF/PNG, and the `.npy` truth fields (float64, shape (H, W, 2), px).
//!
//! Pixel convention (docs/piv.md, "Conventions"): pixel (row r, col c) is
//! the unit square centred at x = c, y = r; x to the right, y downwards.

use crate::error::InputError;
use anyhow::{Context, Result};
use std::path::Path;

/// A grey image in f32 (raw grey levels, not normalised), row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Img {
    pub w: usize,
    pub h: usize,
    pub data: Vec<f32>,
}

impl Img {
    pub fn new(w: usize, h: usize) -> Self {
        Img { w, h, data: vec![0.0; w * h] }
    }
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.w + x]
    }
}

/// Read a grey 8- or 16-bit TIFF or PNG. Colour images are refused (a PIV
/// camera records grey levels; converting colour silently would hide a
/// mistake).
pub fn read_grey(path: &Path) -> Result<Img, InputError> {
    let img = image::ImageReader::open(path)
        .map_err(|e| InputError::new(path, "", format!("cannot open image: {e}")))?
        .with_guessed_format()
        .map_err(|e| InputError::new(path, "", format!("cannot read image: {e}")))?
        .decode()
        .map_err(|e| InputError::new(path, "", format!("cannot decode image (expected 8- or 16-bit grey TIFF/PNG): {e}")))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w < 8 || h < 8 {
        return Err(InputError::new(path, "size", format!("{w} x {h} px is too small for PIV")));
    }
    let data: Vec<f32> = match img {
        image::DynamicImage::ImageLuma8(b) => b.into_raw().into_iter().map(|v| v as f32).collect(),
        image::DynamicImage::ImageLuma16(b) => b.into_raw().into_iter().map(|v| v as f32).collect(),
        image::DynamicImage::ImageLumaA8(b) => b.into_raw().chunks(2).map(|p| p[0] as f32).collect(),
        image::DynamicImage::ImageLumaA16(b) => b.into_raw().chunks(2).map(|p| p[0] as f32).collect(),
        other => return Err(InputError::new(path, "pixel format", format!("{:?} is not a grey 8/16-bit image", other.color()))),
    };
    Ok(Img { w, h, data })
}

/// Write a 16-bit grey image (values rounded and clipped to 0..=65535) as
/// TIFF or PNG by the file extension, atomically.
pub fn write_u16(path: &Path, img: &Img) -> Result<()> {
    let raw: Vec<u16> = img.data.iter().map(|v| v.round().clamp(0.0, 65535.0) as u16).collect();
    let buf = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(img.w as u32, img.h as u32, raw).context("image buffer size")?;
    let fmt = match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("png") => image::ImageFormat::Png,
        _ => image::ImageFormat::Tiff,
    };
    let mut bytes = Vec::new();
    buf.write_to(&mut std::io::Cursor::new(&mut bytes), fmt).with_context(|| format!("encoding {}", path.display()))?;
    crate::io::atomic::write_atomic(path, &bytes)
}

/// Write a displacement field as a float64 `.npy` array of shape (h, w, 2)
/// (component last: u, v in px).
pub fn write_npy_field(path: &Path, w: usize, h: usize, uv: &[[f64; 2]]) -> Result<()> {
    let data: Vec<f64> = uv.iter().flatten().copied().collect();
    crate::io::npy::write_f64(path, &[h, w, 2], &data)
}

/// A truth field read from a `.npy` file of shape (H, W, 2), px.
#[derive(Debug, Clone)]
pub struct TruthField {
    pub w: usize,
    pub h: usize,
    pub uv: Vec<[f64; 2]>,
}

impl TruthField {
    /// Bilinear sample at (x, y) in px (pixel-centre convention), clamped to the image.
    pub fn sample(&self, x: f64, y: f64) -> [f64; 2] {
        let xf = x.clamp(0.0, (self.w - 1) as f64);
        let yf = y.clamp(0.0, (self.h - 1) as f64);
        let (x0, y0) = ((xf.floor() as usize).min(self.w.saturating_sub(2)), (yf.floor() as usize).min(self.h.saturating_sub(2)));
        let (fx, fy) = (xf - x0 as f64, yf - y0 as f64);
        let g = |c: usize, r: usize| self.uv[r * self.w + c];
        let mut out = [0.0; 2];
        for (k, o) in out.iter_mut().enumerate() {
            *o = (1.0 - fy) * ((1.0 - fx) * g(x0, y0)[k] + fx * g(x0 + 1, y0)[k]) + fy * ((1.0 - fx) * g(x0, y0 + 1)[k] + fx * g(x0 + 1, y0 + 1)[k]);
        }
        out
    }
}

/// Read a truth field: float64 or float32, shape (H, W, 2), finite values.
pub fn read_npy_field(path: &Path) -> Result<TruthField, InputError> {
    let arr = crate::io::npy::read_f64(path)?;
    if arr.shape.len() != 3 || arr.shape[2] != 2 {
        return Err(InputError::new(path, "npy header", format!("shape must be (H, W, 2), got {:?}", arr.shape)));
    }
    let (h, w) = (arr.shape[0], arr.shape[1]);
    let mut uv = Vec::with_capacity(h * w);
    for (i, p) in arr.data.chunks_exact(2).enumerate() {
        if !p[0].is_finite() || !p[1].is_finite() {
            return Err(InputError::new(path, format!("row {}, column {}", i / w, i % w), "non-finite displacement"));
        }
        uv.push([p[0], p[1]]);
    }
    Ok(TruthField { w, h, uv })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_fields_round_trip_and_sample_bilinearly() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("t.npy");
        let (w, h) = (4, 3);
        let uv: Vec<[f64; 2]> = (0..w * h).map(|i| [(i % w) as f64 * 0.5, -((i / w) as f64)]).collect();
        write_npy_field(&p, w, h, &uv).unwrap();
        let t = read_npy_field(&p).unwrap();
        assert_eq!((t.w, t.h), (w, h));
        assert_eq!(t.uv, uv);
        assert_eq!(t.sample(1.5, 0.25), [0.75, -0.25]);
        assert_eq!(t.sample(-3.0, 9.0), [0.0, -2.0]);
        crate::io::npy::write_f64(&p, &[3, 4], &[0.0; 12]).unwrap();
        assert!(read_npy_field(&p).unwrap_err().to_string().contains("shape must be (H, W, 2)"));
    }
}
