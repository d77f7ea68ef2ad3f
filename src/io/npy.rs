//! NumPy `.npy` arrays of floats on the `npyz` crate: written as C-order
//! little-endian float64, read from float64 or float32 (either byte order),
//! with the shape checked by the caller.

use crate::error::InputError;
use crate::io::atomic::AtomicFile;
use anyhow::{Context, Result};
use npyz::WriterBuilder;
use std::path::Path;

/// Write `data` (C order) as a float64 array of `shape`, atomically.
pub fn write_f64(path: &Path, shape: &[usize], data: &[f64]) -> Result<()> {
    anyhow::ensure!(shape.iter().product::<usize>() == data.len(), "{}: shape {shape:?} does not match {} values", path.display(), data.len());
    let mut file = AtomicFile::create(path)?;
    let dims: Vec<u64> = shape.iter().map(|&n| n as u64).collect();
    {
        let mut w =
            npyz::WriteOptions::new().default_dtype().shape(&dims).writer(&mut file).begin_nd().with_context(|| format!("writing {}", path.display()))?;
        w.extend(data.iter().copied()).with_context(|| format!("writing {}", path.display()))?;
        w.finish().with_context(|| format!("writing {}", path.display()))?;
    }
    file.commit()
}

/// A float array read from a `.npy` file (values as f64, C order).
#[derive(Debug, Clone)]
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// Read a float32 or float64 `.npy` array.
pub fn read_f64(path: &Path) -> Result<Array, InputError> {
    let bad = |m: String| InputError::new(path, "npy header", m);
    let bytes = std::fs::read(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| bad(format!("not a readable .npy file: {e}")))?;
    if npy.order() != npyz::Order::C {
        return Err(bad("fortran_order arrays are not supported".into()));
    }
    let shape: Vec<usize> = npy.shape().iter().map(|&n| n as usize).collect();
    let descr = npy.dtype().descr();
    let data: Vec<f64> = match descr.trim_matches(['\'', '"']).trim_start_matches(['<', '>', '=', '|']) {
        "f8" => npy.into_vec::<f64>().map_err(|e| bad(format!("reading the data: {e}")))?,
        "f4" => npy.into_vec::<f32>().map_err(|e| bad(format!("reading the data: {e}")))?.into_iter().map(f64::from).collect(),
        _ => return Err(bad(format!("dtype must be float64 or float32, got {descr}"))),
    };
    if data.len() != shape.iter().product::<usize>() {
        return Err(bad("data shorter than the shape".into()));
    }
    Ok(Array { shape, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_float32() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.npy");
        let v: Vec<f64> = (0..12).map(|i| i as f64 * 0.5 - 1.0).collect();
        write_f64(&p, &[2, 3, 2], &v).unwrap();
        let a = read_f64(&p).unwrap();
        assert_eq!(a.shape, vec![2, 3, 2]);
        assert_eq!(a.data, v);
        let p32 = d.path().join("b.npy");
        let mut f = std::fs::File::create(&p32).unwrap();
        let mut w = npyz::WriteOptions::new().default_dtype().shape(&[3]).writer(&mut f).begin_nd().unwrap();
        w.extend([1.5f32, -2.0, 0.25]).unwrap();
        w.finish().unwrap();
        assert_eq!(read_f64(&p32).unwrap().data, vec![1.5, -2.0, 0.25]);
        std::fs::write(&p32, b"not numpy").unwrap();
        assert!(read_f64(&p32).unwrap_err().to_string().contains("npy header"));
    }
}
