//! Bulk numeric outputs whose format the output file's extension chooses
//! (docs/interface.md, "Bulk outputs"): `.npy` (NumPy, [`crate::io::npy`]),
//! `.h5` / `.hdf5` (HDF5, [`H5Out`]), anything else CSV. A user loads a
//! binary output in one call (`numpy.load`, `h5py.File`).
//!
//! [`H5Out`] writes a flat file of named datasets, each with `units` and
//! `axes` attributes, uncompressed and contiguous (written at disk speed);
//! it is written under a temporary name and renamed by [`H5Out::finish`].

use crate::io::atomic::TempTarget;
use crate::io::truth::set_str_attr;
use anyhow::{Context, Result};
use hdf5::types::VarLenUnicode;
use std::path::{Path, PathBuf};

/// The format of a bulk output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Csv,
    Npy,
    Hdf5,
}

impl Format {
    /// The format named by `path`'s extension (case-insensitive): `npy`,
    /// `h5` or `hdf5`; CSV otherwise.
    pub fn of(path: &Path) -> Format {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("npy") => Format::Npy,
            Some("h5" | "hdf5") => Format::Hdf5,
            _ => Format::Csv,
        }
    }
}

/// `path` with `suffix` appended to its file stem and the extension kept:
/// `IMAGE.npy` + `_k_norm` -> `IMAGE_k_norm.npy`.
pub fn sibling(path: &Path, suffix: &str, ext: &str) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!("{stem}{suffix}.{ext}"))
}

/// An HDF5 file of named datasets being written.
pub struct H5Out {
    file: hdf5::File,
    temp: TempTarget,
    path: PathBuf,
}

impl H5Out {
    /// Start `path` (written under a temporary name).
    pub fn create(path: &Path) -> Result<Self> {
        let temp = TempTarget::new(path)?;
        let file = hdf5::File::create(temp.path()).with_context(|| format!("creating {}", path.display()))?;
        Ok(H5Out { file, temp, path: path.to_path_buf() })
    }

    /// The root group, for attributes.
    pub fn root(&self) -> &hdf5::File {
        &self.file
    }

    /// A string attribute on the root group.
    pub fn attr_str(&self, name: &str, value: &str) -> Result<()> {
        set_str_attr(&self.file, name, value)
    }

    /// A float attribute (scalar for one value, else an array) on the root group.
    pub fn attr_f64(&self, name: &str, values: &[f64]) -> Result<()> {
        if let [v] = values {
            self.file.new_attr::<f64>().create(name)?.write_scalar(v)?;
        } else {
            self.file.new_attr::<f64>().shape([values.len()]).create(name)?.write_raw(values)?;
        }
        Ok(())
    }

    /// A dataset of `shape` (C order) with its unit and axes.
    pub fn dataset<T: hdf5::H5Type>(&self, name: &str, shape: &[usize], data: &[T], units: &str, axes: &str) -> Result<()> {
        anyhow::ensure!(shape.iter().product::<usize>() == data.len(), "{}: {name}: shape {shape:?} does not match {} values", self.path.display(), data.len());
        let ds = self.file.new_dataset::<T>().shape(shape.to_vec()).create(name).with_context(|| format!("{}: creating {name}", self.path.display()))?;
        ds.write_raw(data).with_context(|| format!("{}: writing {name}", self.path.display()))?;
        set_str_attr(&ds, "units", units)?;
        set_str_attr(&ds, "axes", axes)
    }

    /// A one-dimensional dataset of strings.
    pub fn strings(&self, name: &str, values: &[String], axes: &str) -> Result<()> {
        let v: Vec<VarLenUnicode> = values.iter().map(|s| s.parse().map_err(|e| anyhow::anyhow!("{name}: {e:?}"))).collect::<Result<_>>()?;
        let ds = self.file.new_dataset::<VarLenUnicode>().shape([v.len()]).create(name).with_context(|| format!("{}: creating {name}", self.path.display()))?;
        ds.write_raw(&v)?;
        set_str_attr(&ds, "axes", axes)
    }

    /// Close the file and rename it to its target.
    pub fn finish(self) -> Result<()> {
        let H5Out { file, temp, path } = self;
        file.close().with_context(|| format!("closing {}", path.display()))?;
        temp.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extension_chooses_the_format() {
        assert_eq!(Format::of(Path::new("a/IMAGE.npy")), Format::Npy);
        assert_eq!(Format::of(Path::new("IMAGE.H5")), Format::Hdf5);
        assert_eq!(Format::of(Path::new("x.hdf5")), Format::Hdf5);
        assert_eq!(Format::of(Path::new("IMAGE.csv")), Format::Csv);
        assert_eq!(Format::of(Path::new("IMAGE")), Format::Csv);
        assert_eq!(sibling(Path::new("d/IMAGE.npy"), "_k_norm", "npy"), Path::new("d/IMAGE_k_norm.npy"));
    }

    #[test]
    fn datasets_and_attributes_read_back() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("o.h5");
        let h = H5Out::create(&p).unwrap();
        h.attr_f64("pixel_size_m", &[0.0025]).unwrap();
        h.attr_f64("origin_m", &[-0.04, -0.04]).unwrap();
        h.attr_str("note", "n").unwrap();
        let v: Vec<f64> = (0..6).map(|k| k as f64 * 0.7 - 1.1).collect();
        h.dataset("a", &[2, 3], &v, "1", "frame, pixel").unwrap();
        h.strings("labels", &["x".into(), "y, z".into()], "frame").unwrap();
        h.finish().unwrap();
        let f = hdf5::File::open(&p).unwrap();
        let ds = f.dataset("a").unwrap();
        assert_eq!(ds.shape(), vec![2, 3]);
        assert_eq!(ds.read_raw::<f64>().unwrap(), v);
        assert_eq!(f.attr("pixel_size_m").unwrap().read_scalar::<f64>().unwrap(), 0.0025);
        assert_eq!(f.attr("origin_m").unwrap().read_raw::<f64>().unwrap(), vec![-0.04, -0.04]);
        let labels: Vec<String> = f.dataset("labels").unwrap().read_raw::<VarLenUnicode>().unwrap().iter().map(|s| s.to_string()).collect();
        assert_eq!(labels, vec!["x", "y, z"]);
    }
}
