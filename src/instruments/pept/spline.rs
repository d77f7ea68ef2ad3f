//! Cubic smoothing spline in time (Reinsch 1967; the filter of Link et al.
//! 2008 for PEPT locations). For data (t_i, y_i) with standard deviations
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
