//! Normalised median test (Westerweel & Scarano 2005, Exp. Fluids 39:1096)
//! and median replacement of the vectors it rejects (docs/piv.md,
//! "Analysis"). Displacements in px.
//!
//! For vector 0 with its 3 x 3 neighbours i (excluding itself and vectors
//! already known invalid): u_m = median(u_i), r_m = median(|u_i - u_m|),
//! r_0 = |u_0 - u_m| / (r_m + eps), per component; the vector is an
//! outlier when sqrt(r_0u^2 + r_0v^2) > threshold (eps = 0.1 px, threshold 2
//! as recommended there).

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Flags (true = outlier) from the normalised median test. `known_bad`
/// vectors are excluded as neighbours and returned flagged.
pub fn median_test(u: &[f64], v: &[f64], nx: usize, ny: usize, known_bad: &[bool], eps: f64, threshold: f64) -> Vec<bool> {
    let mut flags = known_bad.to_vec();
    // neighbours on the stack (at most 8), no allocation per vector
    let (mut nu, mut nv) = ([0f64; 8], [0f64; 8]);
    let (mut ru, mut rv) = ([0f64; 8], [0f64; 8]);
    for j in 0..ny {
        for i in 0..nx {
            let k = j * nx + i;
            if known_bad[k] {
                continue;
            }
            let mut cnt = 0usize;
            for dj in -1i64..=1 {
                for di in -1i64..=1 {
                    if di == 0 && dj == 0 {
                        continue;
                    }
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii < 0 || jj < 0 || ii >= nx as i64 || jj >= ny as i64 {
                        continue;
                    }
                    let kk = jj as usize * nx + ii as usize;
                    if !known_bad[kk] {
                        nu[cnt] = u[kk];
                        nv[cnt] = v[kk];
                        cnt += 1;
                    }
                }
            }
            if cnt < 2 {
                continue;
            }
            let mu = median(&mut nu[..cnt]);
            let mv = median(&mut nv[..cnt]);
            for q in 0..cnt {
                ru[q] = (nu[q] - mu).abs();
                rv[q] = (nv[q] - mv).abs();
            }
            let rmu = median(&mut ru[..cnt]);
            let rmv = median(&mut rv[..cnt]);
            let r0u = (u[k] - mu).abs() / (rmu + eps);
            let r0v = (v[k] - mv).abs() / (rmv + eps);
            if (r0u * r0u + r0v * r0v).sqrt() > threshold {
                flags[k] = true;
            }
        }
    }
    flags
}

/// Replace flagged vectors by the median of their unflagged 3 x 3
/// neighbours, sweeping until every flagged vector has been replaced
/// (vectors replaced in one sweep serve as neighbours in the next). Where
/// no vector at all is valid the field is set to zero.
pub fn replace_flagged(u: &mut [f64], v: &mut [f64], nx: usize, ny: usize, flags: &[bool]) {
    let mut ok: Vec<bool> = flags.iter().map(|f| !f).collect();
    if !ok.iter().any(|o| *o) {
        u.iter_mut().for_each(|x| *x = 0.0);
        v.iter_mut().for_each(|x| *x = 0.0);
        return;
    }
    loop {
        let mut updates = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                if ok[k] {
                    continue;
                }
                let mut nu = Vec::with_capacity(8);
                let mut nv = Vec::with_capacity(8);
                for jj in j.saturating_sub(1)..(j + 2).min(ny) {
                    for ii in i.saturating_sub(1)..(i + 2).min(nx) {
                        let kk = jj * nx + ii;
                        if kk != k && ok[kk] {
                            nu.push(u[kk]);
                            nv.push(v[kk]);
                        }
                    }
                }
                if !nu.is_empty() {
                    updates.push((k, median(&mut nu), median(&mut nv)));
                }
            }
        }
        if updates.is_empty() {
            break;
        }
        for (k, a, b) in updates {
            u[k] = a;
            v[k] = b;
            ok[k] = true;
        }
    }
}
