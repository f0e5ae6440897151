//! One RK4 stage of the sensitivity propagation, on rows stored as 4-wide lanes.
//!
//! Rows of the nx×(nx+nu) sensitivity matrices are padded to whole lanes of
//! four f64 and every kernel copies a lane in, computes, and writes it out, so
//! the loops vectorise without alias checks (AVX2 when available).

/// Four consecutive row entries.
pub(super) type Lane = [f64; 4];

/// Lanes per row for nx + nu columns.
pub(super) fn lanes(nx: usize, nu: usize) -> usize {
    (nx + nu).div_ceil(4)
}

/// A sparse matrix by rows: `ptr[r]..ptr[r + 1]` index `col` (compressed rows).
pub(super) struct RowPattern {
    pub ptr: Vec<usize>,
    pub col: Vec<usize>,
}

impl RowPattern {
    pub fn new(rows: usize, cols: usize, entries: &[(usize, usize)]) -> Self {
        let mut sorted: Vec<(usize, usize)> = entries
            .iter()
            .copied()
            .filter(|&(r, c)| r < rows && c < cols)
            .collect();
        sorted.sort_unstable();
        sorted.dedup();
        let mut ptr = vec![0; rows + 1];
        for &(r, _) in &sorted {
            ptr[r + 1] += 1;
        }
        for r in 0..rows {
            ptr[r + 1] += ptr[r];
        }
        Self {
            ptr,
            col: sorted.into_iter().map(|(_, c)| c).collect(),
        }
    }
    pub fn row(&self, r: usize) -> &[usize] {
        &self.col[self.ptr[r]..self.ptr[r + 1]]
    }
}

#[inline(always)]
fn axpy(dst: &mut [Lane], a: f64, src: &[Lane]) {
    for (d, s) in dst.iter_mut().zip(src) {
        let (x, mut y) = (*s, *d);
        for k in 0..4 {
            y[k] += a * x[k];
        }
        *d = y;
    }
}

#[inline(always)]
fn scale(dst: &mut [Lane], a: f64, src: &[Lane]) {
    for (d, s) in dst.iter_mut().zip(src) {
        let x = *s;
        *d = [a * x[0], a * x[1], a * x[2], a * x[3]];
    }
}

/// out = s + c·d.
#[inline(always)]
fn lincomb(out: &mut [Lane], s: &[Lane], c: f64, d: &[Lane]) {
    for (o, (s, d)) in out.iter_mut().zip(s.iter().zip(d)) {
        let (x, y) = (*s, *d);
        *o = [
            x[0] + c * y[0],
            x[1] + c * y[1],
            x[2] + c * y[2],
            x[3] + c * y[3],
        ];
    }
}

#[inline(always)]
fn add_at(row: &mut [Lane], col: usize, v: f64) {
    row[col / 4][col % 4] += v;
}

/// One stage: ∂k = A ∂X + [0 | B] row by row over the structural non-zeros
/// (A, B column-major), then, in one sweep over all lanes, the next stage's
/// ∂X = S + c_{i+1} δ ∂k and the weighted sum Σ b_i ∂k_i.
pub(super) struct Stage<'a> {
    pub nx: usize,
    pub a_pattern: &'a RowPattern,
    pub b_pattern: &'a RowPattern,
    pub a_values: &'a [f64],
    pub b_values: &'a [f64],
    /// ∂X of this stage.
    pub src: &'a [Lane],
    /// S at the start of the substep.
    pub s: &'a [Lane],
    pub ds_next: &'a mut [Lane],
    pub dacc: &'a mut [Lane],
    /// ∂k of this stage.
    pub dk: &'a mut [Lane],
    /// Stage index 0..4, its weight b_i, and c_{i+1} δ (unused at stage 3).
    pub stage: usize,
    pub b: f64,
    pub next_c: f64,
    /// ∂X = [I | 0] (first stage of an interval): ∂k = [A | B] directly.
    pub identity: bool,
}

impl Stage<'_> {
    pub fn run(self, simd: bool) {
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: `simd` is only true when AVX2 and FMA were detected at
            // run time (see `crate::simd::available`).
            unsafe { self.run_avx2() };
            return;
        }
        let _ = simd;
        self.body();
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_avx2(self) {
        self.body();
    }

    #[inline(always)]
    fn body(self) {
        let nx = self.nx;
        let wl = self.dk.len() / nx;
        for (r, dk) in self.dk.chunks_exact_mut(wl).enumerate() {
            let a_cols = self.a_pattern.row(r);
            if self.identity {
                dk.fill([0.0; 4]);
                for &col in a_cols {
                    dk[col / 4][col % 4] = self.a_values[col * nx + r];
                }
                for &col in self.b_pattern.row(r) {
                    add_at(dk, nx + col, self.b_values[col * nx + r]);
                }
                continue;
            }
            if a_cols.is_empty() {
                dk.fill([0.0; 4]);
            }
            for (i, &col) in a_cols.iter().enumerate() {
                let a = self.a_values[col * nx + r];
                let row = &self.src[col * wl..(col + 1) * wl];
                if i == 0 {
                    scale(dk, a, row);
                } else if a != 0.0 {
                    axpy(dk, a, row);
                }
            }
            for &col in self.b_pattern.row(r) {
                add_at(dk, nx + col, self.b_values[col * nx + r]);
            }
        }
        let (b, c) = (self.b, self.next_c);
        match self.stage {
            0 => {
                lincomb(self.ds_next, self.s, c, self.dk);
                self.dacc.copy_from_slice(self.dk);
            }
            3 => axpy(self.dacc, b, self.dk),
            _ => {
                lincomb(self.ds_next, self.s, c, self.dk);
                axpy(self.dacc, b, self.dk);
            }
        }
    }
}

/// S += f · Σ b_i ∂k_i at the end of a substep.
pub(super) fn finish_substep(s: &mut [Lane], f: f64, dacc: &[Lane], simd: bool) {
    #[cfg(target_arch = "x86_64")]
    if simd {
        #[target_feature(enable = "avx2,fma")]
        fn avx2(s: &mut [Lane], f: f64, dacc: &[Lane]) {
            axpy(s, f, dacc);
        }
        // SAFETY: as in `Stage::run`.
        unsafe { avx2(s, f, dacc) };
        return;
    }
    let _ = simd;
    axpy(s, f, dacc);
}
