//! Grey images for PIV: reading any 8/16-bit grey TIFF/PNG, writing 16-bit
//! TIFF/PNG, and the `.npy` truth fields (float64, shape (H, W, 2)).
//!
//! Pixel convention (`interface.md`): pixel (row r, col c) is the unit
//! square centred at x = c, y = r; x to the right, y downwards.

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

/// Write a float64 `.npy` array of shape (h, w, 2) (component last: u, v in px).
pub fn write_npy_field(path: &Path, w: usize, h: usize, uv: &[[f64; 2]]) -> Result<()> {
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({h}, {w}, 2), }}");
    // magic(6) + version(2) + len(2) + header + '\n' must be a multiple of 64
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + uv.len() * 16);
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for p in uv {
        bytes.extend_from_slice(&p[0].to_le_bytes());
        bytes.extend_from_slice(&p[1].to_le_bytes());
    }
    crate::io::atomic::write_atomic(path, &bytes)
}

/// A truth field read from a `.npy` file of shape (H, W, 2), little-endian f8 or f4.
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

pub fn read_npy_field(path: &Path) -> Result<TruthField, InputError> {
    let bytes = std::fs::read(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    let bad = |m: &str| InputError::new(path, "npy header", m.to_string());
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("not a .npy file"));
    }
    let (hlen, start) = if bytes[6] == 1 {
        (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
    } else {
        (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
    };
    let header = std::str::from_utf8(bytes.get(start..start + hlen).ok_or_else(|| bad("truncated"))?).map_err(|_| bad("not text"))?;
    let f8 = header.contains("<f8");
    if !f8 && !header.contains("<f4") {
        return Err(bad("dtype must be little-endian float64 or float32"));
    }
    if header.contains("'fortran_order': True") {
        return Err(bad("fortran_order arrays are not supported"));
    }
    let shape_s = header.split("'shape':").nth(1).and_then(|s| s.split(')').next()).ok_or_else(|| bad("no shape"))?;
    let dims: Vec<usize> = shape_s.trim().trim_start_matches('(').split(',').filter_map(|t| t.trim().parse().ok()).collect();
    if dims.len() != 3 || dims[2] != 2 {
        return Err(bad("shape must be (H, W, 2)"));
    }
    let (h, w) = (dims[0], dims[1]);
    let body = &bytes[start + hlen..];
    let sz = if f8 { 8 } else { 4 };
    if body.len() < h * w * 2 * sz {
        return Err(bad("data shorter than the shape"));
    }
    let val = |i: usize| -> f64 {
        let o = i * sz;
        if f8 {
            f64::from_le_bytes(body[o..o + 8].try_into().unwrap())
        } else {
            f32::from_le_bytes(body[o..o + 4].try_into().unwrap()) as f64
        }
    };
    let mut uv = Vec::with_capacity(h * w);
    for i in 0..h * w {
        let (u, v) = (val(2 * i), val(2 * i + 1));
        if !u.is_finite() || !v.is_finite() {
            return Err(InputError::new(path, format!("row {}, column {}", i / w, i % w), "non-finite displacement"));
        }
        uv.push([u, v]);
    }
    Ok(TruthField { w, h, uv })
}
