//! Cubic smoothing spline in time (Reinsch 1967; the filter of Link et al.
//! 2008 for PEPT locations; docs/pept.md, Post-processing). For data (t_i, y_i) with standard deviations
//! sigma_i the spline g minimises integral g''^2 dt subject to
//! sum ((y_i - g(t_i)) / sigma_i)^2 <= S; S = n by default (the expected
//! chi-square of the noise). The Lagrange form minimises
//! sum w_i (y_i - g_i)^2 + lambda integral g''^2, w_i = 1 / sigma_i^2, whose
//! solution (Green & Silverman 1994, ch. 2) is
//!   (R + lambda Q^T W^-1 Q) gamma = Q^T y,   g = y - lambda W^-1 Q gamma,
//! with gamma the second derivatives at the interior knots, Q (n x n-2) the
//! second-difference matrix and R ((n-2) x (n-2)) tridiagonal; the system is
//! pentadiagonal and solved by a banded LDL^T factorisation in O(n).
//! lambda is found by bisection on log(lambda) (the chi-square grows
//! monotonically with lambda).

/// A fitted natural cubic spline: knot times, values and second derivatives.
#[derive(Debug, Clone)]
pub struct Spline {
    pub t: Vec<f64>,
    pub g: Vec<f64>,
    pub gamma: Vec<f64>,
    pub lambda: f64,
    pub chi2: f64,
}

/// Solve the smoothing system for one lambda. `t` strictly increasing,
/// `var` = sigma_i^2 > 0. Returns (g, gamma at all n knots, chi-square).
pub fn fit_lambda(t: &[f64], y: &[f64], var: &[f64], lambda: f64) -> (Vec<f64>, Vec<f64>, f64) {
    let n = t.len();
    if n < 3 {
        return (y.to_vec(), vec![0.0; n], 0.0);
    }
    let h: Vec<f64> = (0..n - 1).map(|i| t[i + 1] - t[i]).collect();
    let m = n - 2;
    // pentadiagonal symmetric M: diagonals d0 (m), d1 (m-1), d2 (m-2); column c <-> knot i = c + 1
    let mut d0 = vec![0.0; m];
    let mut d1 = vec![0.0; m.saturating_sub(1)];
    let mut d2 = vec![0.0; m.saturating_sub(2)];
    let mut rhs = vec![0.0; m];
    for c in 0..m {
        let i = c + 1;
        let (a, b) = (1.0 / h[i - 1], 1.0 / h[i]);
        d0[c] = (h[i - 1] + h[i]) / 3.0 + lambda * (a * a * var[i - 1] + (a + b) * (a + b) * var[i] + b * b * var[i + 1]);
        if c + 1 < m {
            let bn = 1.0 / h[i + 1];
            d1[c] = h[i] / 6.0 + lambda * (-(a + b) * b * var[i] - b * (b + bn) * var[i + 1]);
        }
        if c + 2 < m {
            let bn = 1.0 / h[i + 1];
            d2[c] = lambda * b * bn * var[i + 1];
        }
        rhs[c] = (y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1];
    }
    // banded LDL^T: M = L D L^T, L unit lower with two sub-diagonals (l1, l2)
    let mut dd = vec![0.0; m];
    let mut l1 = vec![0.0; m];
    let mut l2 = vec![0.0; m];
    for c in 0..m {
        let mut v = d0[c];
        if c >= 1 {
            v -= l1[c - 1] * l1[c - 1] * dd[c - 1];
        }
        if c >= 2 {
            v -= l2[c - 2] * l2[c - 2] * dd[c - 2];
        }
        dd[c] = v;
        if c + 1 < m {
            let mut w = d1[c];
            if c >= 1 {
                w -= l1[c - 1] * l2[c - 1] * dd[c - 1];
            }
            l1[c] = w / v;
        }
        if c + 2 < m {
            l2[c] = d2[c] / v;
        }
    }
    // forward, diagonal, backward
    let mut z = rhs;
    for c in 0..m {
        if c >= 1 {
            z[c] -= l1[c - 1] * z[c - 1];
        }
        if c >= 2 {
            z[c] -= l2[c - 2] * z[c - 2];
        }
    }
    for c in 0..m {
        z[c] /= dd[c];
    }
    for c in (0..m).rev() {
        if c + 1 < m {
            z[c] -= l1[c] * z[c + 1];
        }
        if c + 2 < m {
            z[c] -= l2[c] * z[c + 2];
        }
    }
    let mut gamma = vec![0.0; n];
    gamma[1..n - 1].copy_from_slice(&z);
    let mut g = vec![0.0; n];
    let mut chi2 = 0.0;
    for r in 0..n {
        let mut qg = 0.0;
        if r >= 1 {
            qg += gamma[r - 1] / h[r - 1];
        }
        if r >= 1 && r + 1 < n {
            qg -= gamma[r] * (1.0 / h[r - 1] + 1.0 / h[r]);
        }
        if r + 1 < n {
            qg += gamma[r + 1] / h[r];
        }
        let res = lambda * var[r] * qg;
        g[r] = y[r] - res;
        chi2 += res * res / var[r];
    }
    (g, gamma, chi2)
}

/// Smoothing spline with chi-square target `s` (Reinsch's S), by bisection on log lambda.
pub fn smooth(t: &[f64], y: &[f64], sigma: &[f64], s: f64) -> Spline {
    let var: Vec<f64> = sigma.iter().map(|x| (x * x).max(1e-300)).collect();
    let n = t.len();
    if n < 3 {
        return Spline { t: t.to_vec(), g: y.to_vec(), gamma: vec![0.0; n], lambda: 0.0, chi2: 0.0 };
    }
    let hm = (t[n - 1] - t[0]) / (n - 1) as f64;
    let vm = var.iter().sum::<f64>() / n as f64;
    // natural scale: lambda h^-3 var ~ 1
    let l0 = hm * hm * hm / vm;
    let (mut lo, mut hi) = (l0.ln() - 30.0, l0.ln() + 30.0);
    let chi = |ll: f64| fit_lambda(t, y, &var, ll.exp()).2;
    if chi(hi) <= s {
        let (g, gamma, c) = fit_lambda(t, y, &var, hi.exp());
        return Spline { t: t.to_vec(), g, gamma, lambda: hi.exp(), chi2: c };
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if chi(mid) > s {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi - lo < 1e-4 {
            break;
        }
    }
    let lam = (0.5 * (lo + hi)).exp();
    let (g, gamma, c) = fit_lambda(t, y, &var, lam);
    Spline { t: t.to_vec(), g, gamma, lambda: lam, chi2: c }
}

impl Spline {
    fn seg(&self, x: f64) -> usize {
        let n = self.t.len();
        self.t.partition_point(|&v| v <= x).saturating_sub(1).min(n.saturating_sub(2))
    }

    /// Value at x (natural cubic, linear beyond the ends).
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.t.len();
        if n == 1 {
            return self.g[0];
        }
        let i = self.seg(x);
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = ((self.t[i + 1] - x) / h, (x - self.t[i]) / h);
        if x < self.t[0] || x > self.t[n - 1] {
            return self.g[i] * a + self.g[i + 1] * b;
        }
        a * self.g[i] + b * self.g[i + 1] + ((a * a * a - a) * self.gamma[i] + (b * b * b - b) * self.gamma[i + 1]) * h * h / 6.0
    }

    /// First derivative at x.
    pub fn deriv(&self, x: f64) -> f64 {
        let n = self.t.len();
        if n == 1 {
            return 0.0;
        }
        let i = self.seg(x);
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = ((self.t[i + 1] - x) / h, (x - self.t[i]) / h);
        (self.g[i + 1] - self.g[i]) / h + ((1.0 - 3.0 * a * a) * self.gamma[i] + (3.0 * b * b - 1.0) * self.gamma[i + 1]) * h / 6.0
    }
}

/// Noise standard deviation of a series sampled finely relative to its
/// motion, from third differences (var(D^3 e) = 20 sigma^2 for white noise;
/// the jerk contribution is negligible at PEPT location rates): robust MAD
/// estimate 1.4826 median|D^3 y| / sqrt(20).
pub fn noise_sigma(y: &[f64]) -> f64 {
    if y.len() < 8 {
        return f64::NAN;
    }
    let mut d: Vec<f64> = (0..y.len() - 3).map(|i| (y[i + 3] - 3.0 * y[i + 2] + 3.0 * y[i + 1] - y[i]).abs()).collect();
    let k = d.len() / 2;
    d.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    1.4826 * d[k] / 20f64.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Uneven knot times on [0, ~1].
    fn knots(n: usize) -> Vec<f64> {
        (0..n).map(|k| k as f64 / n as f64 + 0.3 / n as f64 * ((k * 7) % 5) as f64 / 5.0).collect()
    }

    #[test]
    fn straight_line_is_reproduced_for_any_smoothing() {
        let t = knots(40);
        let y: Vec<f64> = t.iter().map(|t| 0.7 - 2.5 * t).collect();
        let var = vec![0.01; t.len()];
        for lambda in [0.0, 1e-6, 1.0, 1e6] {
            let (g, gamma, chi2) = fit_lambda(&t, &y, &var, lambda);
            assert!(g.iter().zip(&y).all(|(a, b)| (a - b).abs() < 1e-9), "lambda {lambda}");
            assert!(gamma.iter().all(|c| c.abs() < 1e-6) && chi2 < 1e-12);
            let sp = Spline { t: t.clone(), g, gamma, lambda, chi2 };
            for x in [0.013, 0.5, 0.77] {
                assert!((sp.eval(x) - (0.7 - 2.5 * x)).abs() < 1e-9 && (sp.deriv(x) + 2.5).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn cubic_is_interpolated_exactly_without_smoothing() {
        // lambda = 0 is the natural interpolating spline: g = y at every knot,
        // and away from the free ends it follows the cubic between knots
        // (interpolation error O(h^4), end effects decaying geometrically)
        let t: Vec<f64> = (0..101).map(|k| k as f64 * 0.01).collect();
        let f = |x: f64| 1.0 + x - 3.0 * x * x + 2.0 * x * x * x;
        let y: Vec<f64> = t.iter().map(|&x| f(x)).collect();
        let (g, gamma, chi2) = fit_lambda(&t, &y, &vec![1.0; t.len()], 0.0);
        assert_eq!(g, y);
        assert_eq!(chi2, 0.0);
        let sp = Spline { t: t.clone(), g, gamma, lambda: 0.0, chi2 };
        for (&tk, &gk) in t.iter().zip(&sp.gamma).take(70).skip(30) {
            let x = tk + 0.005;
            assert!((sp.eval(x) - f(x)).abs() < 1e-9, "x {x}: {} vs {}", sp.eval(x), f(x));
            // the second derivative at the knots is the cubic's, 12 x - 6
            assert!((gk - (12.0 * tk - 6.0)).abs() < 1e-6);
        }
    }

    #[test]
    fn banded_solution_matches_the_dense_system() {
        // (R + lambda Q^T W^-1 Q) gamma = Q^T y, g = y - lambda W^-1 Q gamma, built densely
        let n = 12;
        let t = knots(n);
        let y: Vec<f64> = t.iter().map(|x| (5.0 * x).sin()).collect();
        let var: Vec<f64> = (0..n).map(|k| 0.01 * (1.0 + (k % 3) as f64)).collect();
        let lambda = 3e-4;
        let h: Vec<f64> = (0..n - 1).map(|i| t[i + 1] - t[i]).collect();
        let mut q = DMatrix::<f64>::zeros(n, n - 2);
        let mut r = DMatrix::<f64>::zeros(n - 2, n - 2);
        for c in 0..n - 2 {
            let i = c + 1;
            q[(i - 1, c)] = 1.0 / h[i - 1];
            q[(i, c)] = -1.0 / h[i - 1] - 1.0 / h[i];
            q[(i + 1, c)] = 1.0 / h[i];
            r[(c, c)] = (h[i - 1] + h[i]) / 3.0;
            if c + 1 < n - 2 {
                r[(c, c + 1)] = h[i] / 6.0;
                r[(c + 1, c)] = h[i] / 6.0;
            }
        }
        let winv = DMatrix::from_diagonal(&DVector::from_vec(var.clone()));
        let yv = DVector::from_vec(y.clone());
        let m = &r + lambda * q.transpose() * &winv * &q;
        let gamma = m.lu().solve(&(q.transpose() * &yv)).unwrap();
        let g = &yv - lambda * &winv * &q * &gamma;
        let (gb, gammab, _) = fit_lambda(&t, &y, &var, lambda);
        for k in 0..n {
            assert!((gb[k] - g[k]).abs() < 1e-12, "g[{k}] {} vs {}", gb[k], g[k]);
        }
        for c in 0..n - 2 {
            assert!((gammab[c + 1] - gamma[c]).abs() < 1e-9 * gamma.amax(), "gamma[{c}]");
        }
    }

    #[test]
    fn heavy_smoothing_of_a_noisy_line_leaves_two_degrees_of_freedom_of_noise() {
        // As lambda grows the spline tends to the weighted least-squares line;
        // fitted to a straight line plus white noise of sd sigma it keeps
        // E sum (g_i - f_i)^2 = 2 sigma^2 of the n sigma^2 in the data.
        let n = 100;
        let t = knots(n);
        let sigma = 0.02;
        let nd = Normal::new(0.0, sigma).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
        let reps = 400;
        let (mut raw, mut smooth_err) = (0.0, 0.0);
        for _ in 0..reps {
            let f: Vec<f64> = t.iter().map(|x| 0.1 + 0.4 * x).collect();
            let y: Vec<f64> = f.iter().map(|v| v + nd.sample(&mut rng)).collect();
            // a target chi-square far above the noise's: the heaviest smoothing
            let sp = smooth(&t, &y, &vec![sigma; n], 10.0 * n as f64);
            raw += y.iter().zip(&f).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
            smooth_err += sp.g.iter().zip(&f).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
        }
        let raw = raw / (reps as f64 * sigma * sigma);
        let dof = smooth_err / (reps as f64 * sigma * sigma);
        // chi-square(2) per repeat: the mean over 400 has sd 0.1
        assert!((raw / n as f64 - 1.0).abs() < 0.03, "raw {raw}");
        assert!((dof - 2.0).abs() < 0.35, "noise left after smoothing: {dof} sigma^2 (expected 2)");
    }

    #[test]
    fn smoothing_hits_the_chi_square_target() {
        let t: Vec<f64> = (0..300).map(|k| k as f64 * 0.004).collect();
        let nd = Normal::new(0.0, 0.05).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(23);
        let y: Vec<f64> = t.iter().map(|x| (3.0 * x).sin() + nd.sample(&mut rng)).collect();
        let sp = smooth(&t, &y, &vec![0.05; t.len()], t.len() as f64);
        assert!((sp.chi2 / t.len() as f64 - 1.0).abs() < 1e-3, "chi2 {}", sp.chi2);
    }
}
