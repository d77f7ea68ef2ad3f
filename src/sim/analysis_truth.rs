//! The analysis in `truth.h5` (layout in `docs/interface.md`, truth.h5):
//!
//! ```text
//! /analysis                   attrs: start_s, sample_rate_hz
//! /analysis/series/NAME       (n) time_s, bed_height (m), probe_<name>, drop_<name> (Pa)
//! /analysis/spectra/NAME      frequency_hz (Hz), psd (unit^2/Hz): one-sided PSD of each series
//! /analysis/fields            attrs: cells, cell_size_m, origin_m, samples
//!     count                   (nz, ny, nx)     particle visits
//!     mean_velocity           (nz, ny, nx, 3)  m/s, NaN where no particle came [2.36]
//!     rms_velocity            (nz, ny, nx, 3)  m/s
//!     solids_fraction         (nz, ny, nx)     1
//!     solids_flux             (nz, ny, nx, 3)  m/s (volumetric flux <eps_p v>)
//! /analysis/profiles/NAME     position_m (n, 3) and the fields above at n points
//! ```

use super::analysis::Analysis;
use super::cell_average::CellFields;
use super::spectrum::power_spectrum;
use crate::io::truth::write_f64;
use anyhow::Result;

fn flat3(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

/// Write `a` under /analysis of an open truth file.
pub fn write(a: &Analysis, file: &hdf5::File) -> Result<()> {
    let root = file.create_group("analysis")?;
    root.new_attr::<f64>().create("start_s")?.write_scalar(&a.start_s)?;
    root.new_attr::<f64>().create("sample_rate_hz")?.write_scalar(&a.rate_hz())?;
    let s = &a.series;
    let mut named: Vec<(String, &[f64], &str)> = vec![("bed_height".into(), &s.bed_height, "m")];
    named.extend(a.probes.iter().zip(&s.probes).map(|((n, _), x)| (format!("probe_{n}"), x.as_slice(), "Pa")));
    named.extend(a.drops.iter().zip(&s.drops).map(|((n, _), x)| (format!("drop_{n}"), x.as_slice(), "Pa")));
    let series = root.create_group("series")?;
    write_f64(&series, "time_s", &[s.t.len()], &s.t, "s")?;
    let spectra = root.create_group("spectra")?;
    for (name, x, unit) in &named {
        write_f64(&series, name, &[x.len()], x, unit)?;
        let sp = power_spectrum(x, a.rate_hz());
        let g = spectra.create_group(name)?;
        write_f64(&g, "frequency_hz", &[sp.frequency_hz.len()], &sp.frequency_hz, "Hz")?;
        write_f64(&g, "psd", &[sp.psd.len()], &sp.psd, &format!("{unit}^2/Hz"))?;
    }
    let (Some(sums), Some(f)) = (a.fields.as_ref(), a.cell_fields()) else { return Ok(()) };
    let g = root.create_group("fields")?;
    let n = sums.grid.n;
    g.new_attr::<u64>().shape([3]).create("cells")?.write_raw(&n.map(|c| c as u64))?;
    g.new_attr::<f64>().shape([3]).create("cell_size_m")?.write_raw(&sums.grid.h)?;
    g.new_attr::<f64>().shape([3]).create("origin_m")?.write_raw(&sums.grid.lo)?;
    g.new_attr::<u64>().create("samples")?.write_scalar(&sums.samples)?;
    let shape = [n[2], n[1], n[0]];
    write_fields(&g, &shape, &f)?;
    let profiles = root.create_group("profiles")?;
    for l in &a.lines {
        let pts = a.line_cells(l);
        let sel: Vec<usize> = pts.iter().map(|p| p.1).collect();
        let pick = CellFields {
            mean_v: sel.iter().map(|&c| f.mean_v[c]).collect(),
            rms_v: sel.iter().map(|&c| f.rms_v[c]).collect(),
            solids_fraction: sel.iter().map(|&c| f.solids_fraction[c]).collect(),
            solids_flux: sel.iter().map(|&c| f.solids_flux[c]).collect(),
            count: sel.iter().map(|&c| f.count[c]).collect(),
        };
        let pg = profiles.create_group(&l.name)?;
        let xs: Vec<[f64; 3]> = pts.iter().map(|p| p.0).collect();
        write_f64(&pg, "position_m", &[xs.len(), 3], &flat3(&xs), "m")?;
        write_fields(&pg, &[sel.len()], &pick)?;
    }
    Ok(())
}

fn write_fields(g: &hdf5::Group, shape: &[usize], f: &CellFields) -> Result<()> {
    let mut s3 = shape.to_vec();
    s3.push(3);
    let count: Vec<f64> = f.count.iter().map(|&c| c as f64).collect();
    write_f64(g, "count", shape, &count, "1")?;
    write_f64(g, "mean_velocity", &s3, &flat3(&f.mean_v), "m/s")?;
    write_f64(g, "rms_velocity", &s3, &flat3(&f.rms_v), "m/s")?;
    write_f64(g, "solids_fraction", shape, &f.solids_fraction, "1")?;
    write_f64(g, "solids_flux", &s3, &flat3(&f.solids_flux), "m/s")?;
    Ok(())
}
