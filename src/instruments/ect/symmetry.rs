//! Exact block-diagonalisation of S under the mirror symmetries the sensor
//! (N electrodes, N divisible by 4, electrode 1 on +x) shares with the
//! square pixel grid (docs/ect.md, "Reconstruction").
//!
//! - Klein four-group {1, a, b, ab}, a: y -> -y, b: x -> -x. Pixels fall in
//!   orbits of four (x, a x, b x, ab x); the orthonormal 4-point Hadamard
//!   transform of an orbit gives one coefficient per irrep (s_a, s_b) in
//!   (+,+), (-,+), (+,-), (-,-). Electrode pairs are combined the same way
//!   (characters chi = (1, s_a, s_b, s_a s_b)). In these bases S splits into
//!   four blocks of about 66/4 x 812/4: block_r(i, o) = sum over the pair
//!   combination v_i and the orbit members g of v_i(m) `S(m, orbit_o[g])`
//!   chi_r(g) / 2, so the two products of a Landweber iteration cost 4x
//!   fewer multiply-adds.
//! - Diagonal mirror d: (x, y) -> (y, x), electrode k -> N/4 - k (the full
//!   D4 group). It maps the (+,+) and (-,-) irreps onto themselves, so each
//!   splits into a d-even and a d-odd block; (+,-) and (-,+) are exchanged by
//!   d and stay as they are.
//!
//! The projection onto [0, 1] is done in pixel space (transform, clip,
//! back). The model is used only when S has the symmetries to 1e-9
//! (relative); otherwise [`SymModel::new`] gives None and the plain path of
//! [`super::recon`] runs. The products use the register-tiled f32 kernel of
//! [`super::kernel`].

use super::kernel::{Packed, LANES};
use crate::simd::Avx2;
use faer::{Mat, MatRef};

/// How the Landweber iteration is laid out. Every layout computes the same
/// iteration (the symmetry-adapted one in an orthonormal basis), so images
/// agree to f32 rounding; only the speed differs (`spoutlab ect bench`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Use the symmetry-adapted blocks when S has the mirror symmetries.
    pub symmetry: bool,
    /// Also split the (+,+) and (-,-) blocks by the diagonal mirror (D4).
    pub diagonal: bool,
    /// Frames per sub-block of the tiled iteration (rounded up to a
    /// multiple of [`LANES`]).
    pub sub_block: usize,
}

/// Default frames per sub-block: 64 frames keep the four irreps' images
/// (4 x 203 x 64 x 4 B = 208 KB) and the packed blocks (110 KB) within a
/// 512 KB L2 cache.
pub const DEFAULT_SUB_BLOCK: usize = 64;

impl Default for Layout {
    fn default() -> Self {
        Layout { symmetry: true, diagonal: true, sub_block: DEFAULT_SUB_BLOCK }
    }
}

/// Pair combination or pixel-coefficient combination: (index, coefficient).
type Comb = Vec<(usize, f64)>;

/// Irrep characters' signs (s_a, s_b) in the order (+,+), (-,+), (+,-), (-,-).
const SIGNS: [(f64, f64); 4] = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];

/// Characters chi_r(g) of irrep r on the group elements (1, a, b, ab).
fn characters(r: usize) -> [f64; 4] {
    let (sa, sb) = SIGNS[r];
    [1.0, sa, sb, sa * sb]
}

/// The S block of one irrep, packed for the kernel.
enum IrrepBlock {
    /// One block (pairs of the irrep x orbits) and its transpose.
    Whole { a: Packed, at: Packed },
    /// Split into d-even and d-odd blocks.
    Split(Split),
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
    /// [even, odd] blocks and their transposes.
    a: [Packed; 2],
    at: [Packed; 2],
}

/// The symmetry-adapted linear model.
pub struct SymModel {
    /// Pixel orbits: 4 active-pixel indices (x, a x, b x, ab x).
    orbits: Vec<[usize; 4]>,
    /// Per irrep: pair basis vectors as sparse (pair index, coefficient) lists.
    pair_basis: [Vec<Comb>; 4],
    blocks: [IrrepBlock; 4],
    /// Frames per sub-block of the tiled iteration.
    sub_block: usize,
}

/// Electrode pairs (i < j) and the pair each one maps to under the mirrors
/// a (electrode k -> N - k), b (k -> N/2 - k) and d (k -> N/4 - k), mod N.
struct PairMaps {
    pairs: Vec<(usize, usize)>,
    a: Vec<usize>,
    b: Vec<usize>,
    d: Vec<usize>,
}

impl PairMaps {
    fn new(ne: usize) -> PairMaps {
        let mut pairs = Vec::new();
        for i in 0..ne {
            for j in i + 1..ne {
                pairs.push((i, j));
            }
        }
        let index = |i: usize, j: usize| -> usize {
            let (lo, hi) = if i < j { (i, j) } else { (j, i) };
            pairs.iter().position(|&q| q == (lo, hi)).expect("mirror image of a pair is a pair")
        };
        let map = |e: &dyn Fn(usize) -> usize| -> Vec<usize> { pairs.iter().map(|&(i, j)| index(e(i), e(j))).collect() };
        let a = map(&|k| (ne - k) % ne);
        let b = map(&|k| (ne / 2 + ne - k) % ne);
        let d = map(&|k| (ne / 4 + ne - k) % ne);
        PairMaps { pairs, a, b, d }
    }
}

/// The Klein orbits of the active pixels of an n x n grid (row-major
/// indices): a flips the row, b the column. None when an orbit leaves the
/// active set or has fewer than four distinct members.
fn pixel_orbits(n: usize, active: &[usize]) -> Option<Vec<[usize; 4]>> {
    let mut act_of = vec![usize::MAX; n * n];
    for (k, &p) in active.iter().enumerate() {
        act_of[p] = k;
    }
    let pa = |p: usize| (n - 1 - p / n) * n + p % n;
    let pb = |p: usize| (p / n) * n + (n - 1 - p % n);
    let mut seen = vec![false; active.len()];
    let mut orbits = Vec::new();
    for (k, &p) in active.iter().enumerate() {
        if seen[k] {
            continue;
        }
        let o = [p, pa(p), pb(p), pa(pb(p))].map(|q| act_of[q]);
        if o.contains(&usize::MAX) {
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
    Some(orbits)
}

/// Whether S (n_pairs x n_act) is invariant under a, b and ab to 1e-9 of
/// its largest entry: S(g m, g p) = S(m, p).
fn is_klein_symmetric(s: MatRef<'_, f64>, orbits: &[[usize; 4]], maps: &PairMaps) -> bool {
    let na = s.ncols();
    let smax = (0..s.nrows()).flat_map(|m| (0..na).map(move |k| (m, k))).map(|(m, k)| s[(m, k)].abs()).fold(0.0, f64::max);
    for m in 0..maps.pairs.len() {
        for o in orbits {
            let (ma, mb) = (maps.a[m], maps.b[m]);
            let mab = maps.a[mb];
            for (mm, q) in [(ma, o[1]), (mb, o[2]), (mab, o[3])] {
                if (s[(mm, q)] - s[(m, o[0])]).abs() > 1e-9 * smax {
                    return false;
                }
            }
        }
    }
    true
}

/// Orthonormal pair basis of each irrep: per pair orbit (m, a m, b m, ab m),
/// the character-weighted sum, normalised (empty when it vanishes).
fn klein_pair_basis(maps: &PairMaps) -> [Vec<Comb>; 4] {
    let mut basis: [Vec<Comb>; 4] = Default::default();
    let mut seen = vec![false; maps.pairs.len()];
    for m in 0..maps.pairs.len() {
        if seen[m] {
            continue;
        }
        let orb = [m, maps.a[m], maps.b[m], maps.a[maps.b[m]]];
        for &q in &orb {
            seen[q] = true;
        }
        for (r, irrep) in basis.iter_mut().enumerate() {
            let chi = characters(r);
            let mut v: Comb = Vec::new();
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
                irrep.push(v);
            }
        }
    }
    basis
}

/// Even and odd basis of an involutive signed permutation i -> (j, sigma):
/// the new basis vectors (even ones first) as combinations of the old, and
/// the number of even ones.
fn split_basis(perm: &[(usize, f64)]) -> (Vec<Comb>, usize) {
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

/// Whether a signed map is an involutive signed permutation.
fn is_signed_involution(perm: &[(usize, f64)]) -> bool {
    perm.iter().enumerate().all(|(i, &(j, sg))| j != usize::MAX && (sg.abs() - 1.0).abs() < 1e-9 && perm[j].0 == i)
}

/// The diagonal-mirror split of irrep `r` ((+,+) or (-,-)): the new pair
/// basis (in pair space) and the change of pixel coefficients, or None when
/// d does not act as a signed permutation on the irrep's bases.
fn diagonal_split(
    r: usize,
    n: usize,
    active: &[usize],
    orbits: &[[usize; 4]],
    basis: &[Comb],
    maps: &PairMaps,
) -> Option<(Vec<Comb>, Vec<Comb>, usize, usize)> {
    let chi = characters(r);
    // Position (orbit, member) of every active pixel.
    let mut pix_orbit = vec![(usize::MAX, 0usize); n * n];
    for (o, orb) in orbits.iter().enumerate() {
        for g in 0..4 {
            pix_orbit[active[orb[g]]] = (o, g);
        }
    }
    let dpix = |p: usize| (p % n) * n + p / n;
    // Pixel coefficients: d u_o = sigma u_o'.
    let mut pperm = Vec::with_capacity(orbits.len());
    for orb in orbits {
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
    let mut qperm = Vec::with_capacity(basis.len());
    for v in basis {
        let dv: Comb = v.iter().map(|&(m, c)| (maps.d[m], c)).collect();
        let mut best = (usize::MAX, 0.0f64);
        for (i2, w) in basis.iter().enumerate() {
            let dot: f64 = dv.iter().map(|&(m, c)| w.iter().filter(|x| x.0 == m).map(|x| x.1 * c).sum::<f64>()).sum();
            if dot.abs() > best.1.abs() {
                best = (i2, dot);
            }
        }
        qperm.push(best);
    }
    if !is_signed_involution(&pperm) || !is_signed_involution(&qperm) {
        return None;
    }
    let (pix_new, ne_pix) = split_basis(&pperm);
    let (pair_new, ne_pair) = split_basis(&qperm);
    // New pair basis vectors in pair space.
    let new_basis: Vec<Comb> = pair_new
        .iter()
        .map(|comb| {
            let mut v: Comb = Vec::new();
            for &(i, c) in comb {
                for &(m, x) in &basis[i] {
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
    Some((new_basis, pix_new, ne_pix, ne_pair))
}

/// The S block of irrep r in the pair basis `basis` and the Klein pixel
/// coefficients (rows: basis vectors, columns: orbits).
fn klein_block(s: MatRef<'_, f64>, basis: &[Comb], orbits: &[[usize; 4]], r: usize) -> Mat<f64> {
    let chi = characters(r);
    Mat::<f64>::from_fn(basis.len(), orbits.len(), |i, j| {
        let mut acc = 0.0;
        for &(m, c) in &basis[i] {
            for g in 0..4 {
                acc += c * s[(m, orbits[j][g])] * chi[g] * 0.5;
            }
        }
        acc
    })
}

/// Pack the split blocks of a Klein block `b` (new pair basis x Klein
/// orbits): columns mixed to the new pixel basis, B' = B Q, whose
/// even-odd cross terms must vanish (to 1e-9 of its largest entry).
fn pack_split(b: &Mat<f64>, pix_new: &[Comb], ne_pix: usize, ne_pair: usize) -> Option<Split> {
    let (p, no) = (b.nrows(), b.ncols());
    let bn = Mat::<f64>::from_fn(p, no, |i, j| pix_new[j].iter().map(|&(o, c)| c * b[(i, o)]).sum());
    let bmax = (0..p).flat_map(|i| (0..no).map(move |j| (i, j))).map(|(i, j)| bn[(i, j)].abs()).fold(0.0, f64::max);
    let (pe, qe) = (ne_pair, ne_pix);
    let cross = (0..p).flat_map(|i| (0..no).map(move |j| (i, j))).filter(|&(i, j)| (i < pe) != (j < qe)).map(|(i, j)| bn[(i, j)].abs()).fold(0.0, f64::max);
    if cross > 1e-9 * bmax {
        return None;
    }
    let mut inv = vec![Vec::new(); no];
    for (j, comb) in pix_new.iter().enumerate() {
        for &(o, c) in comb {
            inv[o].push((j, c as f32));
        }
    }
    let fwd: Vec<Vec<(usize, f32)>> = pix_new.iter().map(|comb| comb.iter().map(|&(o, c)| (o, c as f32)).collect()).collect();
    let a = [Packed::new(pe, qe, |i, j| bn[(i, j)] as f32), Packed::new(p - pe, no - qe, |i, j| bn[(pe + i, qe + j)] as f32)];
    let at = [Packed::new(qe, pe, |i, j| bn[(j, i)] as f32), Packed::new(no - qe, p - pe, |i, j| bn[(pe + j, qe + i)] as f32)];
    Some(Split { ne_pix, ne_pair, fwd, inv, a, at })
}

impl SymModel {
    /// `s`: n_pairs x n_act (active pixels `active` of an n x n grid, `ne`
    /// electrodes). None when the sensor or S lacks the symmetries.
    pub fn new(s: MatRef<'_, f64>, ne: usize, n: usize, active: &[usize], layout: &Layout) -> Option<SymModel> {
        if ne < 4
            || !ne.is_multiple_of(4)
            || !n.is_multiple_of(2)
            || s.nrows() != ne * (ne - 1) / 2
            || s.ncols() != active.len()
            || active.iter().any(|&p| p >= n * n)
        {
            return None;
        }
        let orbits = pixel_orbits(n, active)?;
        let maps = PairMaps::new(ne);
        if !is_klein_symmetric(s, &orbits, &maps) {
            return None;
        }
        let mut pair_basis = klein_pair_basis(&maps);
        // (new pixel basis, even pixel count, even pair count) of split irreps.
        let mut split_of: [Option<(Vec<Comb>, usize, usize)>; 4] = Default::default();
        if layout.diagonal {
            for r in [0usize, 3] {
                if let Some((basis, pix_new, ne_pix, ne_pair)) = diagonal_split(r, n, active, &orbits, &pair_basis[r], &maps) {
                    pair_basis[r] = basis;
                    split_of[r] = Some((pix_new, ne_pix, ne_pair));
                }
            }
        }
        let no = orbits.len();
        let mut blocks = Vec::with_capacity(4);
        for (r, split) in split_of.iter().enumerate() {
            let b = klein_block(s, &pair_basis[r], &orbits, r);
            blocks.push(match split {
                Some((pix_new, ne_pix, ne_pair)) => IrrepBlock::Split(pack_split(&b, pix_new, *ne_pix, *ne_pair)?),
                None => IrrepBlock::Whole { a: Packed::new(b.nrows(), no, |i, j| b[(i, j)] as f32), at: Packed::new(no, b.nrows(), |i, j| b[(j, i)] as f32) },
            });
        }
        let blocks: [IrrepBlock; 4] = blocks.try_into().ok()?;
        let sub_block = layout.sub_block.max(1).div_ceil(LANES) * LANES;
        Some(SymModel { orbits, pair_basis, blocks, sub_block })
    }

    /// Whether the (+,+) and (-,-) blocks are split by the diagonal mirror.
    pub fn uses_d4(&self) -> bool {
        self.blocks.iter().any(|b| matches!(b, IrrepBlock::Split(_)))
    }

    /// Block shapes (rows x columns) per irrep, e.g. `21x203 -> 12x107 + 9x96`.
    pub fn block_shapes(&self) -> Vec<String> {
        let no = self.orbits.len();
        self.blocks
            .iter()
            .zip(&self.pair_basis)
            .map(|(b, pb)| match b {
                IrrepBlock::Whole { .. } => format!("{}x{no}", pb.len()),
                IrrepBlock::Split(sp) => format!("{}x{no} -> {}x{} + {}x{}", pb.len(), sp.ne_pair, sp.ne_pix, pb.len() - sp.ne_pair, no - sp.ne_pix),
            })
            .collect()
    }

    /// Frames per sub-block of the tiled iteration.
    pub fn sub_block(&self) -> usize {
        self.sub_block
    }

    /// Projected (or plain) Landweber from the start image `g0` (n_act x F,
    /// already clipped); the iteration of the plain path, in the adapted
    /// basis, with the register-tiled kernel of [`super::kernel`] on
    /// sub-blocks of frames (every frame is computed independently, so the
    /// grouping does not change the result).
    ///
    /// `stop`: per-frame residual thresholds |lambda - S g| (discrepancy
    /// principle): a frame's image is taken at the first iteration whose
    /// residual is at or below its threshold. Returns the images and, per
    /// frame, the number of updates its image has (= `iterations` when the
    /// threshold was not reached). Err((iteration, growth)) when the
    /// residual grew 1000-fold (divergence).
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
        let simd = Avx2::get();
        let mut out = Mat::<f64>::zeros(g0.nrows(), f);
        let mut stops = vec![iterations; f];
        let run = Run { iterations, a: alpha as f32, project, simd };
        let mut c0 = 0;
        while c0 < f {
            let c1 = (c0 + self.sub_block).min(f);
            let mut tiles = self.load(lam, g0, c0, c1);
            self.iterate(&run, &mut tiles, stop.map(|s| &s[c0..c1]), &mut out, &mut stops[c0..c1])?;
            c0 = c1;
        }
        if out.norm_l2().is_finite() {
            Ok((out, stops))
        } else {
            Err((iterations, f64::INFINITY))
        }
    }

    /// Pair-basis rows of irrep r.
    fn np(&self, r: usize) -> usize {
        self.pair_basis[r].len()
    }

    /// Frames c0..c1 into the tiled layout: lambda in the pair bases, g0 in
    /// the adapted pixel coefficients.
    fn load(&self, lam: MatRef<'_, f64>, g0: &Mat<f64>, c0: usize, c1: usize) -> Tiles {
        const L: usize = LANES;
        let nt = (c1 - c0).div_ceil(L);
        let no = self.orbits.len();
        let np = [0, 1, 2, 3].map(|r| self.np(r));
        let mut t = Tiles {
            c0,
            frames: c1 - c0,
            nt,
            lam: np.map(|p| vec![0.0f32; nt * p * L]),
            res: np.map(|p| vec![0.0f32; nt * p * L]),
            g: [0; 4].map(|_| vec![0.0f32; nt * no * L]),
            klein: [vec![0.0f32; nt * no * L], vec![0.0f32; nt * no * L]],
        };
        for jj in c0..c1 {
            let (tt, l) = ((jj - c0) / L, (jj - c0) % L);
            for ((basis, lam_r), p) in self.pair_basis.iter().zip(t.lam.iter_mut()).zip(np) {
                for (i, v) in basis.iter().enumerate() {
                    lam_r[(tt * p + i) * L + l] = v.iter().map(|&(m, c)| c * lam[(m, jj)]).sum::<f64>() as f32;
                }
            }
            for (o, orb) in self.orbits.iter().enumerate() {
                let y = hadamard([0, 1, 2, 3].map(|g| g0[(orb[g], jj)] as f32));
                for (g_r, y_r) in t.g.iter_mut().zip(y) {
                    g_r[(tt * no + o) * L + l] = y_r;
                }
            }
        }
        // Split irreps: Klein coefficients -> even/odd coefficients.
        let mut tmp = vec![0.0f32; no * L];
        for r in [0usize, 3] {
            if let IrrepBlock::Split(sp) = &self.blocks[r] {
                for tt in 0..nt {
                    let tile = &mut t.g[r][tt * no * L..(tt + 1) * no * L];
                    tmp.copy_from_slice(tile);
                    mix(&sp.fwd, &tmp, tile);
                }
            }
        }
        t
    }

    /// The iteration on one sub-block; frames that stop (or all, at the
    /// end) are written to `out`.
    fn iterate(&self, run: &Run, t: &mut Tiles, stop: Option<&[f64]>, out: &mut Mat<f64>, stops: &mut [usize]) -> Result<(), (usize, f64)> {
        let mut r0 = f64::NAN;
        let mut done = vec![false; t.frames];
        let mut n_done = 0;
        for it in 0..run.iterations {
            self.residual(run.simd, t);
            if it == 0 || it % 10 == 9 {
                let rn = t.res.iter().flat_map(|m| m.iter()).map(|&v| (v as f64) * (v as f64)).sum::<f64>().sqrt();
                if it == 0 {
                    r0 = rn.max(1e-30);
                } else if !rn.is_finite() || rn > 1e3 * r0.max(1e-12) {
                    return Err((it, rn / r0));
                }
            }
            if let Some(thr) = stop {
                for j in 0..t.frames {
                    if !done[j] && self.frame_residual(t, j) <= thr[j] {
                        done[j] = true;
                        n_done += 1;
                        stops[j] = it;
                        self.write_frame(t, j, run.project, out);
                    }
                }
                if n_done == t.frames {
                    return Ok(());
                }
            }
            self.update(run, t);
            if run.project {
                self.project(run.simd, t);
            }
        }
        for (j, &d) in done.iter().enumerate() {
            if !d {
                self.write_frame(t, j, run.project, out);
            }
        }
        Ok(())
    }

    /// r = lambda - S g, per irrep and tile.
    fn residual(&self, simd: Option<Avx2>, t: &mut Tiles) {
        const L: usize = LANES;
        let no = self.orbits.len();
        for r in 0..4 {
            let p = self.np(r);
            for tt in 0..t.nt {
                let gt = &t.g[r][tt * no * L..(tt + 1) * no * L];
                let rt = &mut t.res[r][tt * p * L..(tt + 1) * p * L];
                let lt = &t.lam[r][tt * p * L..(tt + 1) * p * L];
                match &self.blocks[r] {
                    IrrepBlock::Whole { a, .. } => a.apply_tile(simd, gt, rt, Some(lt), -1.0),
                    IrrepBlock::Split(sp) => {
                        let (pe, qe) = (sp.ne_pair, sp.ne_pix);
                        let (r_e, r_o) = rt.split_at_mut(pe * L);
                        sp.a[0].apply_tile(simd, &gt[..qe * L], r_e, Some(&lt[..pe * L]), -1.0);
                        sp.a[1].apply_tile(simd, &gt[qe * L..], r_o, Some(&lt[pe * L..]), -1.0);
                    }
                }
            }
        }
    }

    /// g += alpha S^T r, per irrep and tile.
    fn update(&self, run: &Run, t: &mut Tiles) {
        const L: usize = LANES;
        let no = self.orbits.len();
        for r in 0..4 {
            let p = self.np(r);
            for tt in 0..t.nt {
                let rt = &t.res[r][tt * p * L..(tt + 1) * p * L];
                let gt = &mut t.g[r][tt * no * L..(tt + 1) * no * L];
                match &self.blocks[r] {
                    IrrepBlock::Whole { at, .. } => at.apply_tile(run.simd, rt, gt, None, run.a),
                    IrrepBlock::Split(sp) => {
                        let (pe, qe) = (sp.ne_pair, sp.ne_pix);
                        let (g_e, g_o) = gt.split_at_mut(qe * L);
                        sp.at[0].apply_tile(run.simd, &rt[..pe * L], g_e, None, run.a);
                        sp.at[1].apply_tile(run.simd, &rt[pe * L..], g_o, None, run.a);
                    }
                }
            }
        }
    }

    /// Clip to [0, 1] in pixel space: split irreps to Klein coefficients,
    /// per orbit and lane to the four pixel values, clamp, back.
    fn project(&self, simd: Option<Avx2>, t: &mut Tiles) {
        const L: usize = LANES;
        let no = self.orbits.len();
        let splits = [0usize, 3].map(|r| match &self.blocks[r] {
            IrrepBlock::Split(sp) => Some(sp),
            IrrepBlock::Whole { .. } => None,
        });
        for (sp, (r, kl)) in splits.iter().zip([0usize, 3].into_iter().zip(t.klein.iter_mut())) {
            if let Some(sp) = sp {
                for tt in 0..t.nt {
                    mix(&sp.inv, &t.g[r][tt * no * L..(tt + 1) * no * L], &mut kl[tt * no * L..(tt + 1) * no * L]);
                }
            }
        }
        let [g0, g1, g2, g3] = &mut t.g;
        let [k0, k3] = &mut t.klein;
        let c0: &mut [f32] = if splits[0].is_some() { k0 } else { g0 };
        let c3: &mut [f32] = if splits[1].is_some() { k3 } else { g3 };
        project_orbits(simd, c0, g1, g2, c3);
        for (sp, (r, kl)) in splits.iter().zip([0usize, 3].into_iter().zip(t.klein.iter())) {
            if let Some(sp) = sp {
                for tt in 0..t.nt {
                    mix(&sp.fwd, &kl[tt * no * L..(tt + 1) * no * L], &mut t.g[r][tt * no * L..(tt + 1) * no * L]);
                }
            }
        }
    }

    /// |lambda - S g| of frame j of the sub-block (the pair bases are
    /// orthonormal, so the norm in the adapted basis is the pair-space one).
    fn frame_residual(&self, t: &Tiles, j: usize) -> f64 {
        let (tt, l) = (j / LANES, j % LANES);
        let mut r2 = 0.0f64;
        for r in 0..4 {
            let p = self.np(r);
            for i in 0..p {
                let v = t.res[r][(tt * p + i) * LANES + l] as f64;
                r2 += v * v;
            }
        }
        r2.sqrt()
    }

    /// Klein-basis coefficient of irrep r, orbit o, tile tt, lane l.
    #[inline]
    fn klein(&self, t: &Tiles, r: usize, tt: usize, o: usize, l: usize) -> f32 {
        let no = self.orbits.len();
        match &self.blocks[r] {
            IrrepBlock::Whole { .. } => t.g[r][(tt * no + o) * LANES + l],
            IrrepBlock::Split(sp) => sp.inv[o].iter().map(|&(j, c)| c * t.g[r][(tt * no + j) * LANES + l]).sum(),
        }
    }

    /// Frame j of the sub-block from the adapted coefficients into `out`.
    fn write_frame(&self, t: &Tiles, j: usize, project: bool, out: &mut Mat<f64>) {
        let (tt, l) = (j / LANES, j % LANES);
        for (o, orb) in self.orbits.iter().enumerate() {
            let x = hadamard([0, 1, 2, 3].map(|r| self.klein(t, r, tt, o, l)));
            for g in 0..4 {
                // Clipped images stay in [0, 1] exactly (the transform adds f32 round-off).
                out[(orb[g], t.c0 + j)] = if project { (x[g] as f64).clamp(0.0, 1.0) } else { x[g] as f64 };
            }
        }
    }
}

/// Settings of one Landweber run.
struct Run {
    iterations: usize,
    /// Relaxation alpha.
    a: f32,
    project: bool,
    simd: Option<Avx2>,
}

/// Work arrays of one sub-block of frames in the tiled layout
/// [tile][row][lane]; padding lanes stay zero.
struct Tiles {
    /// First frame of the sub-block.
    c0: usize,
    frames: usize,
    /// Tiles of [`LANES`] frames.
    nt: usize,
    /// Per irrep: lambda and the residual in the pair basis (nt x np x L).
    lam: [Vec<f32>; 4],
    res: [Vec<f32>; 4],
    /// Per irrep: image coefficients (nt x orbits x L); split irreps hold
    /// their even/odd coefficients.
    g: [Vec<f32>; 4],
    /// Klein coefficients of the split irreps (0 and 3) during projection.
    klein: [Vec<f32>; 2],
}

/// Clip to [0, 1] in pixel space: per orbit and lane, to the four pixel
/// values, clamp, back (the transform is its own inverse).
fn project_orbits(simd: Option<Avx2>, g0: &mut [f32], g1: &mut [f32], g2: &mut [f32], g3: &mut [f32]) {
    match simd {
        #[cfg(target_arch = "x86_64")]
        Some(t) => t.call(Project { g: [g0, g1, g2, g3] }),
        _ => project_lanes(g0, g1, g2, g3),
    }
}

/// The projection in an AVX2 frame (the loop is vectorised by the compiler;
/// min/max and the transform's adds and halvings round the same in any
/// lane width).
#[cfg(target_arch = "x86_64")]
struct Project<'a> {
    g: [&'a mut [f32]; 4],
}

#[cfg(target_arch = "x86_64")]
impl crate::simd::Avx2Kernel for Project<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self, _: Avx2) {
        let [g0, g1, g2, g3] = self.g;
        project_lanes(g0, g1, g2, g3)
    }
}

#[inline(always)]
fn project_lanes(g0: &mut [f32], g1: &mut [f32], g2: &mut [f32], g3: &mut [f32]) {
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
