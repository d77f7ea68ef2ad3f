//! Gather the finished variants' `report.json` values into one table
//! (`collected.csv` and `collected.h5`) and plot each collected metric over
//! the first one or two grid axes (`plots/<metric>.png`).

use super::plan::Plan;
use super::regime::{classify_run, Thresholds};
use super::task::{state, State};
use crate::io::table::TableWriter;
use crate::plot::{chart, heatmap, Axes, Series};
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// The gathered table: one row per finished variant.
pub struct Collected {
    /// Variant ids.
    pub ids: Vec<String>,
    /// Seeds (-1 where the case's own seed was used).
    pub seeds: Vec<i64>,
    /// Per varied parameter, its value in each row (TOML text).
    pub params: Vec<(String, Vec<String>)>,
    /// Per collected path, its value in each row (NaN where absent).
    pub metrics: Vec<(String, Vec<f64>)>,
    /// Per text column (the regime letter when the study classifies), its
    /// value in each row.
    pub labels: Vec<(String, Vec<String>)>,
    /// Variants not finished (id, state).
    pub missing: Vec<(String, State)>,
}

/// Numeric columns the regime classification adds: its code (A = 1 ...
/// F = 6, for the map) and the spectral features it used.
const REGIME_METRICS: [&str; 3] = ["regime.code", "regime.dominant_frequency_hz", "regime.peak_power_fraction"];

/// The number at dotted `path` of a JSON document (booleans as 0/1). Keys
/// may contain dots themselves (a probe named `plate_0.01`): at each level
/// the shortest run of parts that is a key is taken, then longer ones.
pub fn lookup(doc: &serde_json::Value, path: &str) -> Option<f64> {
    let parts: Vec<&str> = path.split('.').collect();
    find(doc, &parts)
}

fn find(v: &serde_json::Value, parts: &[&str]) -> Option<f64> {
    if parts.is_empty() {
        return v.as_f64().or_else(|| v.as_bool().map(|b| b as u8 as f64));
    }
    (1..=parts.len()).find_map(|k| v.get(parts[..k].join(".")).and_then(|next| find(next, &parts[k..])))
}

/// Read every finished variant of the study in `dir`.
pub fn gather(plan: &Plan, dir: &Path) -> Result<Collected> {
    let mut c = Collected {
        ids: vec![],
        seeds: vec![],
        params: plan.param_names.iter().map(|p| (p.clone(), vec![])).collect(),
        metrics: plan.collect.iter().map(|m| (m.clone(), vec![])).collect(),
        labels: vec![],
        missing: vec![],
    };
    if plan.regime_drop.is_some() {
        c.metrics.extend(REGIME_METRICS.iter().map(|m| (m.to_string(), vec![])));
        c.labels.push(("regime".into(), vec![]));
    }
    for (i, v) in plan.variants.iter().enumerate() {
        let st = state(plan, dir, i);
        if st != State::Done {
            c.missing.push((v.id.clone(), st));
            continue;
        }
        let file = plan.run_dir(dir, i).join("report.json");
        let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file)?).with_context(|| format!("reading {}", file.display()))?;
        c.ids.push(v.id.clone());
        c.seeds.push(v.seed.map(|s| s as i64).unwrap_or(-1));
        for (name, col) in &mut c.params {
            col.push(plan.param(i, name).unwrap_or("").to_string());
        }
        for (path, col) in c.metrics.iter_mut().take(plan.collect.len()) {
            col.push(lookup(&doc, path).unwrap_or(f64::NAN));
        }
        if let Some(drop) = &plan.regime_drop {
            let r = classify_run(&plan.run_dir(dir, i), drop, &Thresholds::default())?;
            let k = plan.collect.len();
            c.metrics[k].1.push((r.regime.letter() as u8 - b'A' + 1) as f64);
            c.metrics[k + 1].1.push(r.features.dominant_frequency_hz);
            c.metrics[k + 2].1.push(r.features.peak_power_fraction);
            c.labels[0].1.push(r.regime.letter().to_string());
        }
    }
    Ok(c)
}

/// Write `collected.csv` (shortest exact number formatting) and `collected.h5`.
pub fn write_tables(c: &Collected, dir: &Path) -> Result<()> {
    let mut w = TableWriter::create(&dir.join("collected.csv"))?;
    let mut header = vec!["variant".to_string(), "seed".to_string()];
    header.extend(c.params.iter().map(|(n, _)| n.clone()));
    header.extend(c.labels.iter().map(|(n, _)| n.clone()));
    header.extend(c.metrics.iter().map(|(n, _)| n.clone()));
    w.header(&header)?;
    for r in 0..c.ids.len() {
        let mut row = vec![c.ids[r].clone(), c.seeds[r].to_string()];
        row.extend(c.params.iter().map(|(_, col)| col[r].clone()));
        row.extend(c.labels.iter().map(|(_, col)| col[r].clone()));
        row.extend(c.metrics.iter().map(|(_, col)| if col[r].is_nan() { String::new() } else { format!("{:e}", col[r]) }));
        w.fields(&row)?;
    }
    w.finish()?;
    write_h5(c, &dir.join("collected.h5"))
}

fn write_h5(c: &Collected, path: &Path) -> Result<()> {
    use hdf5::types::VarLenUnicode;
    let temp = crate::io::atomic::TempTarget::new(path)?;
    {
        let f = hdf5::File::create(temp.path()).with_context(|| format!("creating {}", temp.path().display()))?;
        let strings =
            |v: &[String]| -> Result<Vec<VarLenUnicode>> { v.iter().map(|s| s.parse::<VarLenUnicode>().map_err(|e| anyhow::anyhow!("{e}"))).collect() };
        f.new_dataset_builder().with_data(&strings(&c.ids)?).create("variant")?;
        f.new_dataset_builder().with_data(&c.seeds).create("seed")?;
        let params = f.create_group("params")?;
        for (name, col) in &c.params {
            params.new_dataset_builder().with_data(&strings(col)?).create(name.as_str())?;
        }
        let labels = f.create_group("labels")?;
        for (name, col) in &c.labels {
            labels.new_dataset_builder().with_data(&strings(col)?).create(name.as_str())?;
        }
        let metrics = f.create_group("metrics")?;
        for (name, col) in &c.metrics {
            metrics.new_dataset_builder().with_data(col).create(name.as_str())?;
        }
    }
    temp.commit()
}

/// Numeric value of a parameter cell, if it is a number.
fn num(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok()
}

/// Plot each metric: over the first axis (mean over seeds, and each run as
/// a marker) for one axis; as a map over the first two axes for two or more.
pub fn plot(plan: &Plan, c: &Collected, dir: &Path) -> Result<Vec<String>> {
    let mut written = vec![];
    if plan.axes == 0 || c.ids.is_empty() {
        return Ok(written);
    }
    let pdir = dir.join("plots");
    std::fs::create_dir_all(&pdir)?;
    let x_name = &c.params[0].0;
    let xs: Vec<Option<f64>> = c.params[0].1.iter().map(|s| num(s)).collect();
    for (m, col) in &c.metrics {
        let file = pdir.join(format!("{}.png", m.replace('.', "_")));
        if plan.axes == 1 {
            let mut by_x: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
            let mut runs = vec![];
            for (x, y) in xs.iter().zip(col) {
                if let (Some(x), true) = (x, y.is_finite()) {
                    by_x.entry(x.to_bits()).or_insert((*x, vec![])).1.push(*y);
                    runs.push((*x, *y));
                }
            }
            let mut mean: Vec<(f64, f64)> = by_x.values().map(|(x, ys)| (*x, ys.iter().sum::<f64>() / ys.len() as f64)).collect();
            mean.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart(&file, &format!("{}: {m}", plan.name), x_name, m, &[Series::line("mean over seeds", mean), Series::markers("runs", runs)], Axes::default())?;
        } else {
            let ys: Vec<Option<f64>> = c.params[1].1.iter().map(|s| num(s)).collect();
            let mut ux: Vec<f64> = xs.iter().flatten().copied().collect();
            let mut uy: Vec<f64> = ys.iter().flatten().copied().collect();
            for u in [&mut ux, &mut uy] {
                u.sort_by(f64::total_cmp);
                u.dedup();
            }
            if ux.len() < 2 || uy.len() < 2 {
                continue;
            }
            let mut sum = vec![(0.0, 0usize); ux.len() * uy.len()];
            for ((x, y), v) in xs.iter().zip(&ys).zip(col) {
                if let (Some(x), Some(y), true) = (x, y, v.is_finite()) {
                    let (ix, iy) = (ux.iter().position(|u| u == x).unwrap_or(0), uy.iter().position(|u| u == y).unwrap_or(0));
                    let cell = &mut sum[iy * ux.len() + ix];
                    cell.0 += v;
                    cell.1 += 1;
                }
            }
            let vals: Vec<f64> = sum.iter().map(|(s, n)| if *n > 0 { s / *n as f64 } else { f64::NAN }).collect();
            let (lo, hi) = vals.iter().filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            let (dx, dy) = ((ux[ux.len() - 1] - ux[0]) / (ux.len() - 1) as f64, (uy[uy.len() - 1] - uy[0]) / (uy.len() - 1) as f64);
            let xr = (ux[0] - 0.5 * dx, ux[ux.len() - 1] + 0.5 * dx);
            let yr = (uy[0] - 0.5 * dy, uy[uy.len() - 1] + 0.5 * dy);
            let hi = if hi > lo { hi } else { lo + 1.0 };
            heatmap(&file, &format!("{}: {m}", plan.name), x_name, &c.params[1].0, &vals, uy.len(), ux.len(), xr, yr, lo, hi)?;
        }
        written.push(file.display().to_string());
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::lookup;

    #[test]
    fn dotted_paths_reach_numbers_and_keys_with_dots() {
        let doc = serde_json::json!({"dem": {"particles": 400, "ok": true}, "analysis": {"drops": {"plate_0.01": {"rms": 12.5}}}});
        assert_eq!(lookup(&doc, "dem.particles"), Some(400.0));
        assert_eq!(lookup(&doc, "dem.ok"), Some(1.0));
        assert_eq!(lookup(&doc, "analysis.drops.plate_0.01.rms"), Some(12.5));
        assert_eq!(lookup(&doc, "dem.missing"), None);
        assert_eq!(lookup(&doc, "dem"), None);
    }
}
