//! ECT on numpy arrays: a sensor (SENSOR.toml) with its normalised
//! sensitivity matrix S [6.1] and reconstruction model, the forward
//! capacitances of the standard phantoms (`ect phantoms`), the analysis of
//! raw capacitance frames (`ect reconstruct`: normalise [6.4], LBP /
//! projected Landweber / Tikhonov, eps_p by a concentration model [6.3],
//! residual [6.6]) and the plane score of a run (docs/ect.md). Images are
//! (n, n) with pixel (row, col) centred at x = -R + (col + 0.5) 2R/n,
//! y = -R + (row + 0.5) 2R/n; 0 outside the circle.

use super::conv::{arg_err, array_nd, f64_data, input_err, json, py_err};
use crate::instruments::ect::analyse::{analyse, MethodSpec};
use crate::instruments::ect::concentration::Concentration;
use crate::instruments::ect::fem::Fem;
use crate::instruments::ect::phantoms::phantom_caps;
use crate::instruments::ect::recon::Recon;
use crate::instruments::ect::score::score_plane;
use crate::instruments::ect::sensitivity::{compute, load_or_compute, SensorModel};
use crate::instruments::ect::sensor::Sensor;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use std::path::Path;

/// A sensor and its linear model, computed once.
#[pyclass(frozen, module = "spoutlab._native")]
struct EctSensor {
    sensor: Sensor,
    model: SensorModel,
    recon: Recon,
    from_cache: bool,
}

/// eps_p images and residuals of a reconstruction.
type EpsResidual<'py> = (Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArray1<f64>>);

/// The content of a CAPS.csv.
type CapsFile<'py> = (Vec<String>, Option<Vec<f64>>, Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Option<String>);

type Phantoms<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>, Vec<String>);

impl EctSensor {
    fn n(&self) -> usize {
        self.sensor.pixels
    }

    /// (F, n, n) image stack argument `name` as F vectors of n^2.
    fn images(&self, name: &str, a: &PyReadonlyArray3<'_, f64>) -> PyResult<Vec<Vec<f64>>> {
        let (d, s) = f64_data(name, a)?;
        let n = self.n();
        if s[1] != n || s[2] != n {
            return Err(arg_err(name, format!("shape must be (frames, {n}, {n}), got {s:?}")));
        }
        Ok(d.chunks_exact(n * n).map(|c| c.to_vec()).collect())
    }

    /// A capacitance vector argument of n_pairs values.
    fn pair_vector(&self, name: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
        let (d, _) = f64_data(name, a)?;
        if d.len() != self.recon.n_pairs {
            return Err(arg_err(name, format!("needs {} values (one per electrode pair), got {}", self.recon.n_pairs, d.len())));
        }
        Ok(d.to_vec())
    }
}

#[pymethods]
impl EctSensor {
    /// Load SENSOR.toml (None: the built-in seed sensor) and compute S
    /// (cached in `cache_dir` as `ect_S_<hash>.csv` when given).
    #[new]
    #[pyo3(signature = (path=None, cache_dir=None))]
    fn new(py: Python<'_>, path: Option<&str>, cache_dir: Option<&str>) -> PyResult<Self> {
        let sensor = match path {
            Some(p) => Sensor::load(Path::new(p)).map_err(input_err)?,
            None => Sensor::seed_default(),
        };
        let (model, from_cache) = py
            .detach(|| match cache_dir {
                Some(d) => load_or_compute(Path::new(d), &sensor),
                None => compute(&sensor).map(|m| (m, false)),
            })
            .map_err(py_err)?;
        let recon = Recon::new(&model.s, model.n_pairs, model.n_pix(), &model.grid.active_idx);
        Ok(EctSensor { sensor, model, recon, from_cache })
    }

    /// The sensor definition with every default, as JSON.
    fn sensor_json(&self) -> PyResult<String> {
        json(&self.sensor)
    }

    #[getter]
    fn pixels(&self) -> usize {
        self.n()
    }

    #[getter]
    fn electrodes(&self) -> usize {
        self.sensor.electrodes
    }

    #[getter]
    fn n_pairs(&self) -> usize {
        self.recon.n_pairs
    }

    #[getter]
    fn inner_radius_m(&self) -> f64 {
        self.sensor.inner_radius_m
    }

    #[getter]
    fn packed_fraction(&self) -> f64 {
        self.sensor.packed_fraction
    }

    /// sigma_max(S): the Landweber step must stay below 2 / sigma_max^2.
    #[getter]
    fn sigma_max(&self) -> f64 {
        self.recon.sigma2.sqrt()
    }

    /// Whether S came from the cache folder.
    #[getter(from_cache)]
    fn cached(&self) -> bool {
        self.from_cache
    }

    /// Normalised S, (n_pairs, n * n), pairs in the order 1-2, 1-3, ...
    fn sensitivity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        array_nd(py, &[self.model.n_pairs, self.model.n_pix()], self.model.s.clone())
    }

    /// Pixels inside the circle, (n, n) bool.
    fn active<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<bool>>> {
        let n = self.n();
        PyArray1::from_vec(py, self.model.grid.active.clone()).reshape([n, n])
    }

    /// Empty and full capacitances, the standard phantoms' capacitances
    /// (P, n_pairs) (pF/m, 2-D field model, no noise), their true images
    /// (P, n, n) (covered fraction) and names (`ect phantoms`).
    #[pyo3(signature = (eps_high=None))]
    fn phantoms<'py>(&self, py: Python<'py>, eps_high: Option<f64>) -> PyResult<Phantoms<'py>> {
        let s = &self.sensor;
        let eh = eps_high.unwrap_or(s.eps_high());
        if !(eh.is_finite() && eh > s.eps_low()) {
            return Err(arg_err("eps_high", format!("{eh} must exceed the gas permittivity {}", s.eps_low())));
        }
        let (empty, full, ph) = py.detach(|| Fem::new(s, s.mesh_h()).and_then(|fem| phantom_caps(s, &fem, eh))).map_err(py_err)?;
        let pf = |v: Vec<f64>| v.into_iter().map(|c| c * 1e12).collect::<Vec<f64>>();
        let np = empty.len();
        let n = self.n();
        let names = ph.iter().map(|p| p.name.clone()).collect();
        let caps: Vec<f64> = ph.iter().flat_map(|p| p.caps.iter().map(|c| c * 1e12)).collect();
        let imgs: Vec<f64> = ph.iter().flat_map(|p| p.image.iter().copied()).collect();
        Ok((
            PyArray1::from_vec(py, pf(empty)),
            PyArray1::from_vec(py, pf(full)),
            array_nd(py, &[ph.len(), np], caps)?,
            array_nd(py, &[ph.len(), n, n], imgs)?,
            names,
        ))
    }

    /// eps_p images (F, n, n) and residuals [6.6] (F,) % of raw frames
    /// (F, n_pairs) with the calibration `empty`, `full` (same unit).
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (frames, empty, full, method, iterations, relaxation, mu_rel, concentration))]
    fn reconstruct<'py>(
        &self,
        py: Python<'py>,
        frames: PyReadonlyArray2<'py, f64>,
        empty: PyReadonlyArray1<'py, f64>,
        full: PyReadonlyArray1<'py, f64>,
        method: &str,
        iterations: usize,
        relaxation: Option<f64>,
        mu_rel: Option<f64>,
        concentration: &str,
    ) -> PyResult<EpsResidual<'py>> {
        let (d, s) = f64_data("frames", &frames)?;
        if s[1] != self.recon.n_pairs {
            return Err(arg_err("frames", format!("needs {} columns (one per electrode pair), got {}", self.recon.n_pairs, s[1])));
        }
        let fr: Vec<Vec<f64>> = d.chunks_exact(s[1]).map(|c| c.to_vec()).collect();
        let (e, f) = (self.pair_vector("empty", &empty)?, self.pair_vector("full", &full)?);
        if let Some(m) = e.iter().zip(&f).position(|(l, h)| l == h) {
            return Err(arg_err("full", format!("equals empty for pair {m}: no range to normalise by")));
        }
        let spec = MethodSpec::parse(method, iterations, relaxation, mu_rel)
            .ok_or_else(|| arg_err("method", format!("`{method}` is not one of landweber, lbp, tikhonov")))?;
        let conc = Concentration::parse(concentration)
            .ok_or_else(|| arg_err("concentration", format!("`{concentration}` is not one of maxwell, maxwell-garnett, parallel")))?;
        let m = spec.method(self.recon.sigma2);
        let an = py.detach(|| analyse(&self.recon, &self.sensor, &fr, &e, &f, m, conc)).map_err(|err| arg_err("relaxation", err.to_string()))?;
        let n = self.n();
        let nf = an.eps.len();
        Ok((array_nd(py, &[nf, n, n], an.eps.into_iter().flatten().collect())?, PyArray1::from_vec(py, an.residual)))
    }

    /// A CAPS.csv (plain or timed layout) for this sensor: labels, times (s,
    /// or None without a `t_s` column), frames (F, n_pairs), the mean
    /// `empty` and `full` calibration rows and the header's unit (or None).
    fn read_caps<'py>(&self, py: Python<'py>, path: &str) -> PyResult<CapsFile<'py>> {
        let c = crate::instruments::ect::caps::read(Path::new(path), self.sensor.electrodes).map_err(input_err)?;
        let nf = c.frames.len();
        let frames = array_nd(py, &[nf, self.recon.n_pairs], c.frames.into_iter().flatten().collect())?;
        Ok((c.labels, c.times, frames, PyArray1::from_vec(py, c.empty), PyArray1::from_vec(py, c.full), c.unit))
    }

    /// Scores of measured eps_p images against true ones (both (F, n, n)),
    /// with each frame's residual [6.6] % (the plane metrics of a run):
    /// JSON of `PlaneMetrics`.
    /// Without residuals (an algorithm that does not compute them) the
    /// metric `residual_percent` is left out.
    #[pyo3(signature = (measured, truth, residual=None))]
    fn score(&self, measured: PyReadonlyArray3<'_, f64>, truth: PyReadonlyArray3<'_, f64>, residual: Option<PyReadonlyArray1<'_, f64>>) -> PyResult<String> {
        let (m, t) = (self.images("measured", &measured)?, self.images("truth", &truth)?);
        let r = match &residual {
            Some(r) => f64_data("residual", r)?.0.to_vec(),
            None => vec![f64::NAN; m.len()],
        };
        if m.len() != t.len() || r.len() != m.len() || m.is_empty() {
            return Err(arg_err("measured/truth/residual", format!("need the same number of frames (> 0), got {}, {}, {}", m.len(), t.len(), r.len())));
        }
        json(&score_plane(&m, &t, &r, &self.model.grid.active_idx).0)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<EctSensor>()
}
