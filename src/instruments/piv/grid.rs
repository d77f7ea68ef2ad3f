//! The grid of interrogation areas (IAs) of one PIV pass (docs/piv.md,
//! "Analysis"): square windows of `win` px, `step` px apart, centred in
//! the image. Pixel-centre convention: window columns c0 .. c0 + win - 1
//! have their centre at x = c0 + (win - 1) / 2 px.

/// Interrogation windows of one pass, row-major (window k = (k % nx, k / nx)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grid {
    /// Window side, px.
    pub win: usize,
    /// Distance between window origins, px.
    pub step: usize,
    pub nx: usize,
    pub ny: usize,
    /// Top-left pixel of window (0, 0).
    pub x0: usize,
    pub y0: usize,
}

impl Grid {
    /// Windows of `win` px with `overlap` (fraction in [0, 1)) over a w x h image.
    pub fn new(w: usize, h: usize, win: usize, overlap: f64) -> Self {
        let step = ((win as f64 * (1.0 - overlap)).round() as usize).max(1);
        Self::with_step(w, h, win, step)
    }

    /// Windows of `win` px every `step` px, as many as fit, centred.
    pub fn with_step(w: usize, h: usize, win: usize, step: usize) -> Self {
        let nx = (w - win) / step + 1;
        let ny = (h - win) / step + 1;
        let x0 = (w - win - (nx - 1) * step) / 2;
        let y0 = (h - win - (ny - 1) * step) / 2;
        Grid { win, step, nx, ny, x0, y0 }
    }

    /// Number of windows.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Top-left pixel of window k.
    pub fn origin(&self, k: usize) -> (usize, usize) {
        (self.x0 + (k % self.nx) * self.step, self.y0 + (k / self.nx) * self.step)
    }

    /// Centre x of window column i, px.
    pub fn xc(&self, i: usize) -> f64 {
        (self.x0 + i * self.step) as f64 + (self.win as f64 - 1.0) / 2.0
    }

    /// Centre y of window row j, px.
    pub fn yc(&self, j: usize) -> f64 {
        (self.y0 + j * self.step) as f64 + (self.win as f64 - 1.0) / 2.0
    }

    pub fn xs(&self) -> Vec<f64> {
        (0..self.nx).map(|i| self.xc(i)).collect()
    }

    pub fn ys(&self) -> Vec<f64> {
        (0..self.ny).map(|j| self.yc(j)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_are_centred_and_cover_the_image() {
        // 256 px, 32 px windows, 50% overlap: 15 windows from column 0 to 255
        let g = Grid::new(256, 100, 32, 0.5);
        assert_eq!((g.step, g.nx, g.x0), (16, 15, 0));
        assert_eq!(g.xc(0), 15.5);
        assert_eq!(g.x0 + (g.nx - 1) * g.step + g.win, 256);
        // 100 px: 5 windows span 96 px, 2 px margin each side
        assert_eq!((g.ny, g.y0), (5, 2));
        assert_eq!(g.origin(g.nx + 1), (16, 18));
    }
}
