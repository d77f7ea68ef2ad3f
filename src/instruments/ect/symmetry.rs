//! Exact block-diagonalisation of S under the two mirror symmetries the
//! sensor (N electrodes, N divisible by 4, electrode 1 on +x) shares with
//! the square pixel grid: y -> -y and x -> -x (the Klein four-group). In
//! the symmetry-adapted bases S splits into four blocks of about 66/4 x
//! 812/4, so the two products of a Landweber iteration cost 4x fewer
//! multiply-adds; the projection onto [0, 1] is done in pixel space after
//! an orthonormal 4-point Hadamard transform per pixel orbit. Used only when
//! S is symmetric to 1e-9 (relative); otherwise the plain path runs. The
//! products use the register-tiled f32 kernel of [`super::kernel`].

use super::kernel::{Kernel, Packed, LANES};
use faer::{Mat, MatRef};

pub struct SymModel {
    /// Pixel orbits: 4 active-pixel indices (x, a x, b x, ab x).
    orbits: Vec<[usize; 4]>,
    /// Per irrep (s_a, s_b) in order (+,+), (-,+), (+,-), (-,-): pair basis
    /// vectors as sparse (pair index, coefficient) lists.
    pair_basis: [Vec<Vec<(usize, f64)>>; 4],
    /// Per irrep: S block (n_pair_rho x n_orbits), f32, packed for the
    /// kernel, and its transpose.
    packed: [Packed; 4],
    packed_t: [Packed; 4],
    /// (+,+) and (-,-): split by the diagonal mirror (D4), if S has it.
    splits: [Option<Split>; 4],
    kernel: Kernel,
}

/// The d-even / d-odd split of one Klein irrep: new pixel coefficients
/// (even first, `ne_pix` of them) as 2-term combinations of the Klein ones,
/// the new pair basis (even first, `ne_pair`), and the two diagonal blocks.
struct Split {
    ne_pix: usize,
    ne_pair: usize,
    /// Per new coefficient: (Klein orbit, coefficient).
    fwd: Vec<Vec<(usize, f32)>>,
    /// Per Klein orbit: (new coefficient, coefficient).
    inv: Vec<Vec<(usize, f32)>>,
    pix_new: Vec<Vec<(usize, f64)>>,
    /// [even, odd] blocks and their transposes.
    packed: Vec<Packed>,
    packed_t: Vec<Packed>,
}

/// Even and odd basis of an involutive signed permutation i -> (j, sigma):
/// returns the new basis vectors (even ones first) as combinations of the
/// old and the number of even ones.
fn split_basis(perm: &[(usize, f64)]) -> (Vec<Vec<(usize, f64)>>, usize) {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let (mut even, mut odd) = (Vec::new(), Vec::new());
    for (i, &(j, sg)) in perm.iter().enumerate() {
        let sg = sg.signum();
        if j == i {
            if sg > 0.0 {
                even.push(vec![(i, 1.0)]);
            } else {
                odd.push(vec![(i, 1.0)]);
            }
        } else if i < j {
            even.push(vec![(i, h), (j, sg * h)]);
            odd.push(vec![(i, h), (j, -sg * h)]);
        }
    }
    let ne = even.len();
    even.extend(odd);
    (even, ne)
}

const SIGNS: [(f64, f64); 4] = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];

impl SymModel {
    /// `s`: n_pairs x n_act (active pixels `active` of an n x n grid).
    pub fn new(s: MatRef<'_, f64>, ne: usize, n: usize, active: &[usize]) -> Option<SymModel> {
        if ne % 4 != 0 || n % 2 != 0 {
            return None;
        }
        let na = active.len();
        let mut act_of = vec![usize::MAX; n * n];
        for (k, &p) in active.iter().enumerate() {
            act_of[p] = k;
        }
        let pa = |p: usize| (n - 1 - p / n) * n + p % n;
        let pb = |p: usize| (p / n) * n + (n - 1 - p % n);
        let mut seen = vec![false; na];
        let mut orbits = Vec::new();
        for (k, &p) in active.iter().enumerate() {
            if seen[k] {
                continue;
            }
            let o = [p, pa(p), pb(p), pa(pb(p))].map(|q| act_of[q]);
            if o.iter().any(|&q| q == usize::MAX) {
                return None;
            }
            let mut uniq = o.to_vec();
            uniq.sort();
            uniq.dedup();
            if uniq.len() != 4 {
                return None;
            }
            for &q in &o {
                seen[q] = true;
            }
            orbits.push(o);
        }
        // Pairs.
        let mut pairs = Vec::new();
        for i in 0..ne {
            for j in i + 1..ne {
                pairs.push((i, j));
            }
        }
        let pidx = |i: usize, j: usize| -> usize {
            let (a, b) = if i < j { (i, j) } else { (j, i) };
            pairs.iter().position(|&q| q == (a, b)).unwrap()
        };
        let ea = |k: usize| (ne - k) % ne;
        let eb = |k: usize| (ne / 2 + ne - k) % ne;
        let ga = |m: usize| pidx(ea(pairs[m].0), ea(pairs[m].1));
        let gb = |m: usize| pidx(eb(pairs[m].0), eb(pairs[m].1));
        // Symmetry check of S.
        let smax = (0..s.nrows()).flat_map(|m| (0..na).map(move |k| (m, k))).map(|(m, k)| s[(m, k)].abs()).fold(0.0, f64::max);
        for m in 0..pairs.len() {
            for o in &orbits {
                let (ma, mb) = (ga(m), gb(m));
                let mab = ga(mb);
                let checks = [(ma, o[1]), (mb, o[2]), (mab, o[3])];
                for (mm, q) in checks {
                    if (s[(mm, q)] - s[(m, o[0])]).abs() > 1e-9 * smax {
                        return None;
                    }
                }
            }
        }
        let mut pair_basis: [Vec<Vec<(usize, f64)>>; 4] = Default::default();
        let mut pseen = vec![false; pairs.len()];
        for m in 0..pairs.len() {
            if pseen[m] {
                continue;
            }
            let orb = [m, ga(m), gb(m), ga(gb(m))];
            for &q in &orb {
                pseen[q] = true;
            }
            for (r, &(sa, sb)) in SIGNS.iter().enumerate() {
                let chi = [1.0, sa, sb, sa * sb];
                let mut v: Vec<(usize, f64)> = Vec::new();
                for (g, &q) in orb.iter().enumerate() {
                    match v.iter_mut().find(|x| x.0 == q) {
                        Some(x) => x.1 += chi[g],
                        None => v.push((q, chi[g])),
                    }
                }
                v.retain(|x| x.1.abs() > 1e-12);
                let nn: f64 = v.iter().map(|x| x.1 * x.1).sum::<f64>().sqrt();
                if nn > 0.0 {
                    for x in v.iter_mut() {
                        x.1 /= nn;
                    }
                    pair_basis[r].push(v);
                }
            }
        }
        let no = orbits.len();
        // Diagonal mirror d: (x, y) -> (y, x), electrode k -> N/4 - k. It
        // maps the (+,+) and (-,-) irreps onto themselves, so each splits
        // into a d-even and a d-odd block (the full D4 group; (+,-) and
        // (-,+) are exchanged by d and stay as they are).
        let mut pix_orbit = vec![(usize::MAX, 0usize); n * n];
        for (o, orb) in orbits.iter().enumerate() {
            for g in 0..4 {
                pix_orbit[active[orb[g]]] = (o, g);
            }
        }
        let dpix = |p: usize| (p % n) * n + p / n;
        let ed = |k: usize| (ne / 4 + ne - k) % ne;
        let gd = |m: usize| pidx(ed(pairs[m].0), ed(pairs[m].1));
        let mut splits: [Option<Split>; 4] = Default::default();
        if std::env::var_os("SPOUTLAB_ECT_NO_D4").is_none() {
            for r in [0usize, 3] {
                let (sa, sb) = SIGNS[r];
                let chi = [1.0, sa, sb, sa * sb];
                // Pixel coefficients: d u_o = sigma u_o'.
                let mut pperm = Vec::with_capacity(no);
                for orb in orbits.iter() {
                    let mut tgt = usize::MAX;
                    let mut sig = 0.0;
                    for g in 0..4 {
                        let (o2, g2) = pix_orbit[dpix(active[orb[g]])];
                        if o2 == usize::MAX {
                            return None;
                        }
                        tgt = o2;
                        sig += 0.25 * chi[g] * chi[g2];
                    }
                    pperm.push((tgt, sig));
                }
                // Pair basis: d v_i = sigma v_i'.
                let pb = &pair_basis[r];
                let mut qperm = Vec::with_capacity(pb.len());
                for v in pb.iter() {
                    let dv: Vec<(usize, f64)> = v.iter().map(|&(m, c)| (gd(m), c)).collect();
                    let mut best = (usize::MAX, 0.0f64);
                    for (i2, w) in pb.iter().enumerate() {
                        let dot: f64 = dv.iter().map(|&(m, c)| w.iter().filter(|x| x.0 == m).map(|x| x.1 * c).sum::<f64>()).sum();
                        if dot.abs() > best.1.abs() {
                            best = (i2, dot);
                        }
                    }
                    qperm.push(best);
                }
                let ok =
                    |perm: &[(usize, f64)]| perm.iter().enumerate().all(|(i, &(j, sg))| j != usize::MAX && (sg.abs() - 1.0).abs() < 1e-9 && perm[j].0 == i);
                if !ok(&pperm) || !ok(&qperm) {
                    continue;
                }
                let (pix_new, ne_pix) = split_basis(&pperm);
                let (pair_new, ne_pair) = split_basis(&qperm);
                // New pair basis vectors in pair space.
                let newpb: Vec<Vec<(usize, f64)>> = pair_new
                    .iter()
                    .map(|comb| {
                        let mut v: Vec<(usize, f64)> = Vec::new();
                        for &(i, c) in comb {
                            for &(m, x) in &pb[i] {
                                match v.iter_mut().find(|y| y.0 == m) {
                                    Some(y) => y.1 += c * x,
                                    None => v.push((m, c * x)),
                                }
                            }
                        }
                        v.retain(|x| x.1.abs() > 1e-12);
                        v
                    })
                    .collect();
                let mut inv = vec![Vec::new(); no];
                for (j, comb) in pix_new.iter().enumerate() {
                    for &(o, c) in comb {
                        inv[o].push((j, c as f32));
                    }
                }
                let fwd: Vec<Vec<(usize, f32)>> = pix_new.iter().map(|comb| comb.iter().map(|&(o, c)| (o, c as f32)).collect()).collect();
                pair_basis[r] = newpb;
                splits[r] = Some(Split { ne_pix, ne_pair, fwd, inv, packed: Vec::new(), packed_t: Vec::new(), pix_new });
            }
        }
        let mk = |r: usize| -> Mat<f64> {
            let (sa, sb) = SIGNS[r];
            let chi = [1.0, sa, sb, sa * sb];
            Mat::<f64>::from_fn(pair_basis[r].len(), no, |i, j| {
                let mut acc = 0.0;
                for &(m, c) in &pair_basis[r][i] {
                    for g in 0..4 {
                        acc += c * s[(m, orbits[j][g])] * chi[g] * 0.5;
                    }
                }
                acc
            })
        };
        let blocks = [mk(0), mk(1), mk(2), mk(3)];
        let packed = [0, 1, 2, 3].map(|r| Packed::new(blocks[r].nrows(), no, |i, j| blocks[r][(i, j)] as f32));
        let packed_t = [0, 1, 2, 3].map(|r| Packed::new(no, blocks[r].nrows(), |i, j| blocks[r][(j, i)] as f32));
        for r in [0usize, 3] {
            let Some(sp) = splits[r].as_mut() else { continue };
            let b = &blocks[r];
            let p = b.nrows();
            // Columns mixed to the new pixel basis: B' = B Q.
            let bn = Mat::<f64>::from_fn(p, no, |i, j| sp.pix_new[j].iter().map(|&(o, c)| c * b[(i, o)]).sum());
            let bmax = (0..p).flat_map(|i| (0..no).map(move |j| (i, j))).map(|(i, j)| bn[(i, j)].abs()).fold(0.0, f64::max);
            let (pe, qe) = (sp.ne_pair, sp.ne_pix);
            let cross =
                (0..p).flat_map(|i| (0..no).map(move |j| (i, j))).filter(|&(i, j)| (i < pe) != (j < qe)).map(|(i, j)| bn[(i, j)].abs()).fold(0.0, f64::max);
            if cross > 1e-9 * bmax {
                return None;
            }
            sp.packed = vec![Packed::new(pe, qe, |i, j| bn[(i, j)] as f32), Packed::new(p - pe, no - qe, |i, j| bn[(pe + i, qe + j)] as f32)];
            sp.packed_t = vec![Packed::new(qe, pe, |i, j| bn[(j, i)] as f32), Packed::new(no - qe, p - pe, |i, j| bn[(pe + j, qe + i)] as f32)];
        }
        if std::env::var_os("SPOUTLAB_ECT_DEBUG").is_some() {
            for r in 0..4 {
                match &splits[r] {
                    Some(sp) => eprintln!(
                        "irrep {r}: {} x {} split into {} x {} and {} x {}",
                        pair_basis[r].len(),
                        no,
                        sp.ne_pair,
                        sp.ne_pix,
                        pair_basis[r].len() - sp.ne_pair,
                        no - sp.ne_pix
                    ),
                    None => eprintln!("irrep {r}: {} x {}", pair_basis[r].len(), no),
                }
            }
        }
        Some(SymModel { orbits, pair_basis, packed, packed_t, splits, kernel: Kernel::detect() })
    }

    /// Whether the (+,+) and (-,-) blocks are split by the diagonal mirror.
    pub fn uses_d4(&self) -> bool {
        self.splits.iter().any(|s| s.is_some())
    }

    /// Klein-basis coefficient of irrep r, orbit o, from the stored coefficients.
    #[inline]
    fn klein(&self, gh: &[Vec<f32>], r: usize, t: usize, o: usize, l: usize) -> f32 {
        let no = self.orbits.len();
        match &self.splits[r] {
            None => gh[r][(t * no + o) * LANES + l],
            Some(sp) => sp.inv[o].iter().map(|&(j, c)| c * gh[r][(t * no + j) * LANES + l]).sum(),
        }
    }

    /// Projected (or plain) Landweber from the start image `g0` (n_act x F,
    /// already clipped); same iteration as the plain path, in the adapted
    /// basis, with the register-tiled kernel of [`super::kernel`] on
    /// sub-blocks of [`sub_block_frames`] frames (every frame is computed
    /// independently, so the grouping does not change the result).
    ///
    /// `stop`: per-frame residual thresholds |lambda - S g| (discrepancy
    /// principle): a frame's image is taken at the first iteration whose
    /// residual is at or below its threshold. Returns the images and, per
    /// frame, the number of updates its image has (= `iterations` when the
    /// threshold was not reached).
    pub fn landweber(
        &self,
        lam: MatRef<'_, f64>,
        g0: &Mat<f64>,
        iterations: usize,
        alpha: f64,
        project: bool,
        stop: Option<&[f64]>,
    ) -> Result<(Mat<f64>, Vec<usize>), (usize, f64)> {
        let f = lam.ncols();
        let sub = sub_block_frames();
        let mut out = Mat::<f64>::zeros(g0.nrows(), f);
        let mut stops = vec![iterations; f];
        let mut c0 = 0;
        while c0 < f {
            let c1 = (c0 + sub).min(f);
            self.landweber_sub(lam, g0, c0, c1, iterations, alpha as f32, project, stop, &mut out, &mut stops)?;
            c0 = c1;
        }
        if out.norm_l2().is_finite() {
            Ok((out, stops))
        } else {
            Err((iterations, f64::INFINITY))
        }
    }

    /// Write frame `jj` (tile t, lane l) from the adapted coefficients into `out`.
    fn write_frame(&self, gh: &[Vec<f32>], t: usize, l: usize, jj: usize, project: bool, out: &mut Mat<f64>) {
        let no = self.orbits.len();
        let _ = no;
        for (o, orb) in self.orbits.iter().enumerate() {
            let x = hadamard([0, 1, 2, 3].map(|r| self.klein(gh, r, t, o, l)));
            for g in 0..4 {
                // Clipped images stay in [0, 1] exactly (the transform adds f32 round-off).
                out[(orb[g], jj)] = if project { (x[g] as f64).clamp(0.0, 1.0) } else { x[g] as f64 };
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn landweber_sub(
        &self,
        lam: MatRef<'_, f64>,
        g0: &Mat<f64>,
        c0: usize,
        c1: usize,
        iterations: usize,
        a: f32,
        project: bool,
        stop: Option<&[f64]>,
        out: &mut Mat<f64>,
        stops: &mut [usize],
    ) -> Result<(), (usize, f64)> {
        const L: usize = LANES;
        let nt = (c1 - c0).div_ceil(L);
        let no = self.orbits.len();
        let np: [usize; 4] = [0, 1, 2, 3].map(|r| self.pair_basis[r].len());
        // Tiled layout: [tile][row][lane]; padding lanes stay zero.
        let mut lh: Vec<Vec<f32>> = (0..4).map(|r| vec![0.0f32; nt * np[r] * L]).collect();
        let mut rh: Vec<Vec<f32>> = (0..4).map(|r| vec![0.0f32; nt * np[r] * L]).collect();
        let mut gh: Vec<Vec<f32>> = (0..4).map(|_| vec![0.0f32; nt * no * L]).collect();
        for jj in c0..c1 {
            let (t, l) = ((jj - c0) / L, (jj - c0) % L);
            for r in 0..4 {
                for (i, v) in self.pair_basis[r].iter().enumerate() {
                    lh[r][(t * np[r] + i) * L + l] = v.iter().map(|&(m, c)| c * lam[(m, jj)]).sum::<f64>() as f32;
                }
            }
            for (o, orb) in self.orbits.iter().enumerate() {
                let y = hadamard([0, 1, 2, 3].map(|g| g0[(orb[g], jj)] as f32));
                for r in 0..4 {
                    gh[r][(t * no + o) * L + l] = y[r];
                }
            }
        }
        // Split irreps: Klein coefficients -> even/odd coefficients.
        let mut tmp = vec![0.0f32; no * L];
        for r in [0usize, 3] {
            if let Some(sp) = &self.splits[r] {
                for t in 0..nt {
                    let tile = &mut gh[r][t * no * L..(t + 1) * no * L];
                    tmp.copy_from_slice(tile);
                    mix(&sp.fwd, &tmp, tile);
                }
            }
        }
        let mut kl0 = vec![0.0f32; nt * no * L];
        let mut kl3 = vec![0.0f32; nt * no * L];
        let kern = self.kernel;
        let mut r0 = f64::NAN;
        let mut done = vec![false; c1 - c0];
        let mut n_done = 0;
        for it in 0..iterations {
            for r in 0..4 {
                let p = np[r];
                for t in 0..nt {
                    let (gt, rt, lt) = (&gh[r][t * no * L..(t + 1) * no * L], &mut rh[r][t * p * L..(t + 1) * p * L], &lh[r][t * p * L..(t + 1) * p * L]);
                    match &self.splits[r] {
                        None => self.packed[r].apply_tile(kern, gt, rt, Some(lt), -1.0),
                        Some(sp) => {
                            let (pe, qe) = (sp.ne_pair, sp.ne_pix);
                            let (r_e, r_o) = rt.split_at_mut(pe * L);
                            sp.packed[0].apply_tile(kern, &gt[..qe * L], r_e, Some(&lt[..pe * L]), -1.0);
                            sp.packed[1].apply_tile(kern, &gt[qe * L..], r_o, Some(&lt[pe * L..]), -1.0);
                        }
                    }
                }
            }
            if it == 0 || it % 10 == 9 {
                let rn = rh.iter().flat_map(|m| m.iter()).map(|&v| (v as f64) * (v as f64)).sum::<f64>().sqrt();
                if it == 0 {
                    r0 = rn.max(1e-30);
                } else if !rn.is_finite() || rn > 1e3 * r0.max(1e-12) {
                    return Err((it, rn / r0));
                }
            }
            if let Some(thr) = stop {
                // Per-frame residual norm (the pair bases are orthonormal, so
                // it equals |lambda - S g| in pair space).
                for jj in c0..c1 {
                    if done[jj - c0] {
                        continue;
                    }
                    let (t, l) = ((jj - c0) / L, (jj - c0) % L);
                    let mut r2 = 0.0f64;
                    for r in 0..4 {
                        for i in 0..np[r] {
                            let v = rh[r][(t * np[r] + i) * L + l] as f64;
                            r2 += v * v;
                        }
                    }
                    if r2.sqrt() <= thr[jj] {
                        done[jj - c0] = true;
                        n_done += 1;
                        stops[jj] = it;
                        self.write_frame(&gh, t, l, jj, project, out);
                    }
                }
                if n_done == c1 - c0 {
                    return Ok(());
                }
            }
            for r in 0..4 {
                let p = np[r];
                for t in 0..nt {
                    let (rt, gt) = (&rh[r][t * p * L..(t + 1) * p * L], &mut gh[r][t * no * L..(t + 1) * no * L]);
                    match &self.splits[r] {
                        None => self.packed_t[r].apply_tile(kern, rt, gt, None, a),
                        Some(sp) => {
                            let (pe, qe) = (sp.ne_pair, sp.ne_pix);
                            let (g_e, g_o) = gt.split_at_mut(qe * L);
                            sp.packed_t[0].apply_tile(kern, &rt[..pe * L], g_e, None, a);
                            sp.packed_t[1].apply_tile(kern, &rt[pe * L..], g_o, None, a);
                        }
                    }
                }
            }
            if project {
                // Split irreps to Klein coefficients, clip in pixel space, back.
                for (r, kl) in [(0usize, &mut kl0), (3, &mut kl3)] {
                    if let Some(sp) = &self.splits[r] {
                        for t in 0..nt {
                            mix(&sp.inv, &gh[r][t * no * L..(t + 1) * no * L], &mut kl[t * no * L..(t + 1) * no * L]);
                        }
                    }
                }
                let (m01, m23) = gh.split_at_mut(2);
                let (m0, m1) = m01.split_at_mut(1);
                let (m2, m3) = m23.split_at_mut(1);
                let g0r: &mut [f32] = if self.splits[0].is_some() { &mut kl0 } else { &mut m0[0] };
                let g3r: &mut [f32] = if self.splits[3].is_some() { &mut kl3 } else { &mut m3[0] };
                project_orbits(kern, g0r, &mut m1[0], &mut m2[0], g3r);
                for (r, kl) in [(0usize, &kl0), (3, &kl3)] {
                    if let Some(sp) = &self.splits[r] {
                        for t in 0..nt {
                            mix(&sp.fwd, &kl[t * no * L..(t + 1) * no * L], &mut gh[r][t * no * L..(t + 1) * no * L]);
                        }
                    }
                }
            }
        }
        for jj in c0..c1 {
            if !done[jj - c0] {
                self.write_frame(&gh, (jj - c0) / L, (jj - c0) % L, jj, project, out);
            }
        }
        Ok(())
    }

    /// Use the given kernel (the scalar one to check the AVX2 one).
    pub fn set_kernel(&mut self, k: Kernel) {
        self.kernel = k;
    }

    pub fn kernel(&self) -> Kernel {
        self.kernel
    }
}

/// Frames per sub-block of the tiled iteration (a multiple of
/// [`LANES`]); `SPOUTLAB_ECT_SUBBLOCK` overrides it for the bench. 64
/// frames keep the four irreps' images (4 x 203 x 64 x 4 B = 208 KB) and the
/// packed blocks (110 KB) in the 512 KB L2 of a Zen-1 core (measured: docs/ect.md).
pub fn sub_block_frames() -> usize {
    static SUB: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *SUB.get_or_init(|| {
        std::env::var("SPOUTLAB_ECT_SUBBLOCK")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .filter(|&v| v > 0)
            .map(|v| v.div_ceil(LANES) * LANES)
            .unwrap_or(DEFAULT_SUB_BLOCK)
    })
}

pub const DEFAULT_SUB_BLOCK: usize = 64;

/// Clip to [0, 1] in pixel space: per orbit and lane, to the four pixel
/// values, clamp, back (the transform is its own inverse).
fn project_orbits(kern: Kernel, g0: &mut [f32], g1: &mut [f32], g2: &mut [f32], g3: &mut [f32]) {
    match kern {
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2Fma => unsafe { project_avx(g0, g1, g2, g3) },
        _ => project_generic(g0, g1, g2, g3),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn project_avx(g0: &mut [f32], g1: &mut [f32], g2: &mut [f32], g3: &mut [f32]) {
    project_generic(g0, g1, g2, g3)
}

#[inline(always)]
fn project_generic(g0: &mut [f32], g1: &mut [f32], g2: &mut [f32], g3: &mut [f32]) {
    let n = g0.len();
    let (g1, g2, g3) = (&mut g1[..n], &mut g2[..n], &mut g3[..n]);
    for i in 0..n {
        let x = hadamard([g0[i], g1[i], g2[i], g3[i]]).map(|v| v.clamp(0.0, 1.0));
        let y = hadamard(x);
        g0[i] = y[0];
        g1[i] = y[1];
        g2[i] = y[2];
        g3[i] = y[3];
    }
}

/// dst[j] = sum_k c src[k] over the combination list of row j, per lane
/// (tiles of `no` rows x LANES).
fn mix(comb: &[Vec<(usize, f32)>], src: &[f32], dst: &mut [f32]) {
    for (j, c) in comb.iter().enumerate() {
        let d = &mut dst[j * LANES..(j + 1) * LANES];
        match c.as_slice() {
            [(k, a)] => {
                let sk = &src[k * LANES..(k + 1) * LANES];
                for l in 0..LANES {
                    d[l] = a * sk[l];
                }
            }
            [(k1, a1), (k2, a2)] => {
                let (s1, s2) = (&src[k1 * LANES..(k1 + 1) * LANES], &src[k2 * LANES..(k2 + 1) * LANES]);
                for l in 0..LANES {
                    d[l] = a1 * s1[l] + a2 * s2[l];
                }
            }
            _ => {
                for l in 0..LANES {
                    d[l] = c.iter().map(|&(k, a)| a * src[k * LANES + l]).sum();
                }
            }
        }
    }
}

/// Orthonormal 4-point transform between orbit members (x, a x, b x, ab x)
/// and irrep coefficients ((+,+), (-,+), (+,-), (-,-)); it is its own inverse.
#[inline(always)]
fn hadamard(x: [f32; 4]) -> [f32; 4] {
    [0.5 * (x[0] + x[1] + x[2] + x[3]), 0.5 * (x[0] - x[1] + x[2] - x[3]), 0.5 * (x[0] + x[1] - x[2] - x[3]), 0.5 * (x[0] - x[1] - x[2] + x[3])]
}
