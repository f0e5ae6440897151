//! Slice kernels of the Riccati recursion ([`super::kkt`]): products with
//! column-major blocks of nalgebra matrices and with [A_k B_k] stored by its
//! non-zero entries per column.
//!
//! The stage blocks are small (tens of rows), where nalgebra's generic
//! gemm/gemv spend more on dispatch, views and bounds than on arithmetic.
//! Every kernel sums in a fixed order (a matrix-vector product adds its
//! columns in order, a dot product its terms in order), so a result does not
//! depend on the instruction set the caller was compiled for. [A B] of the
//! beam OCP is mostly zero (the carried controls' rows select u, the arm's
//! rows are a double integrator, the columns of the carried controls are
//! empty), so its products cost its non-zeros; skipping an exact zero term
//! leaves every sum unchanged.

use nalgebra::DMatrix;

/// y ← y + a x.
#[inline(always)]
pub(super) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// xᵀy, summed in order.
#[inline(always)]
pub(super) fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).fold(0.0, |s, (a, b)| s + a * b)
}

/// A block of a column-major matrix: `rows` rows from `r0` of every column,
/// the columns `ld` entries apart from the block's first one.
#[derive(Clone, Copy)]
pub(super) struct Block<'a> {
    data: &'a [f64],
    ld: usize,
    r0: usize,
    rows: usize,
}

impl<'a> Block<'a> {
    /// Rows r0..r0 + rows of the columns c0.. of `m`.
    #[inline(always)]
    pub(super) fn of(m: &'a DMatrix<f64>, r0: usize, c0: usize, rows: usize) -> Self {
        let ld = m.nrows();
        Self {
            data: &m.as_slice()[(c0 * ld).min(m.len())..],
            ld,
            r0,
            rows,
        }
    }

    /// All of `m`.
    #[inline(always)]
    pub(super) fn all(m: &'a DMatrix<f64>) -> Self {
        Self::of(m, 0, 0, m.nrows())
    }

    /// Column c of the block.
    #[inline(always)]
    pub(super) fn col(&self, c: usize) -> &'a [f64] {
        let s = c * self.ld + self.r0;
        &self.data[s..s + self.rows]
    }

    /// The first n rows of columns c..c + 4 (one bounds check per column, so
    /// the loops over them need none).
    #[inline(always)]
    fn quad(&self, c: usize, n: usize) -> [&'a [f64]; 4] {
        [
            &self.col(c)[..n],
            &self.col(c + 1)[..n],
            &self.col(c + 2)[..n],
            &self.col(c + 3)[..n],
        ]
    }

    /// y ← y + a M x over the first x.len() columns (y has the block's rows).
    /// Four columns per pass over y, each entry summing its columns in order
    /// (as one axpy per column would).
    #[inline(always)]
    pub(super) fn mul_add(&self, a: f64, x: &[f64], y: &mut [f64]) {
        let n = y.len();
        let mut quads = x.chunks_exact(4);
        let mut c = 0;
        for xs in &mut quads {
            let s = [a * xs[0], a * xs[1], a * xs[2], a * xs[3]];
            let [c0, c1, c2, c3] = self.quad(c, n);
            for i in 0..n {
                y[i] = (((y[i] + s[0] * c0[i]) + s[1] * c1[i]) + s[2] * c2[i]) + s[3] * c3[i];
            }
            c += 4;
        }
        for (q, &xc) in quads.remainder().iter().enumerate() {
            axpy(y, a * xc, self.col(c + q));
        }
    }

    /// y ← y + Mᵀ x over the first y.len() columns (x has the block's rows).
    #[inline(always)]
    pub(super) fn tr_mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (c, yc) in y.iter_mut().enumerate() {
            *yc += dot(self.col(c), x);
        }
    }

    /// y ← y + Mᵀ x and w ← w + |M|ᵀ |x| over the first y.len() columns, y
    /// summed as by [`Block::tr_mul_add`].
    #[inline(always)]
    pub(super) fn tr_mul_add_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        for (c, (yc, wc)) in y.iter_mut().zip(w).enumerate() {
            let col = &self.col(c)[..x.len()];
            let (mut s, mut a) = (0.0, 0.0);
            for (m, xi) in col.iter().zip(x) {
                s += m * xi;
                a += m.abs() * xi.abs();
            }
            *yc += s;
            *wc += a;
        }
    }

    /// y ← y + M x and w ← w + |M| |x| over the first x.len() columns, y
    /// summed as by [`Block::mul_add`] with a = 1.
    #[inline(always)]
    pub(super) fn mul_add_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        let n = y.len();
        let w = &mut w[..n];
        let mut quads = x.chunks_exact(4);
        let mut c = 0;
        for xs in &mut quads {
            let [c0, c1, c2, c3] = self.quad(c, n);
            let a = [xs[0].abs(), xs[1].abs(), xs[2].abs(), xs[3].abs()];
            for i in 0..n {
                y[i] = (((y[i] + xs[0] * c0[i]) + xs[1] * c1[i]) + xs[2] * c2[i]) + xs[3] * c3[i];
                w[i] += a[0] * c0[i].abs()
                    + a[1] * c1[i].abs()
                    + a[2] * c2[i].abs()
                    + a[3] * c3[i].abs();
            }
            c += 4;
        }
        for (q, &xc) in quads.remainder().iter().enumerate() {
            let (col, a) = (&self.col(c + q)[..n], xc.abs());
            for i in 0..n {
                y[i] += xc * col[i];
                w[i] += a * col[i].abs();
            }
        }
    }
}

/// The products of a matrix with and without the sums of absolute values
/// (the scale of a residual's rows), chosen at compile time.
pub(super) trait Products {
    /// y ← y + M x.
    fn mul(&self, x: &[f64], y: &mut [f64]);
    /// y ← y + M x and w ← w + |M| |x|, y summed as by `mul`.
    fn mul_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]);
    /// y ← y + Mᵀ x over the first y.len() columns.
    fn tr_mul(&self, x: &[f64], y: &mut [f64]);
    /// y ← y + Mᵀ x and w ← w + |M|ᵀ |x|, y summed as by `tr_mul`.
    fn tr_mul_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]);

    /// M x (Mᵀ x with `TR`) into y, with `ABS` also |M| |x| into w (else w
    /// is untouched).
    #[inline(always)]
    fn product<const TR: bool, const ABS: bool>(&self, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        match (TR, ABS) {
            (false, false) => self.mul(x, y),
            (false, true) => self.mul_abs(x, y, w),
            (true, false) => self.tr_mul(x, y),
            (true, true) => self.tr_mul_abs(x, y, w),
        }
    }
}

impl Products for Block<'_> {
    #[inline(always)]
    fn mul(&self, x: &[f64], y: &mut [f64]) {
        self.mul_add(1.0, x, y);
    }
    #[inline(always)]
    fn mul_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        self.mul_add_abs(x, y, w);
    }
    #[inline(always)]
    fn tr_mul(&self, x: &[f64], y: &mut [f64]) {
        self.tr_mul_add(x, y);
    }
    #[inline(always)]
    fn tr_mul_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        self.tr_mul_add_abs(x, y, w);
    }
}

/// Rows r0..r0 + rows of column c of `m`, writable.
#[inline(always)]
pub(super) fn col_mut(m: &mut DMatrix<f64>, r0: usize, c: usize, rows: usize) -> &mut [f64] {
    let s = c * m.nrows() + r0;
    &mut m.as_mut_slice()[s..s + rows]
}

/// A matrix by the non-zero entries of each column (compressed columns),
/// with room for a dense one of its size so that re-reading never allocates.
#[derive(Debug, Clone)]
pub(super) struct SparseColumns {
    /// Entries of column j: start[j]..start[j + 1].
    start: Vec<usize>,
    row: Vec<usize>,
    val: Vec<f64>,
    /// The column of each entry (for the products that run over all
    /// entries at once).
    col: Vec<usize>,
    /// The columns with an entry, in order: nonempty[..filled].
    nonempty: Vec<usize>,
    filled: usize,
}

impl SparseColumns {
    /// Room for a `rows` × `cols` matrix.
    pub(super) fn new(rows: usize, cols: usize) -> Self {
        Self {
            start: vec![0; cols + 1],
            row: vec![0; rows * cols],
            val: vec![0.0; rows * cols],
            col: vec![0; rows * cols],
            nonempty: vec![0; cols],
            filled: 0,
        }
    }

    /// Re-read the non-zeros of `m` (of the size given to `new`); NaN and
    /// infinite entries are kept.
    #[inline(always)]
    pub(super) fn gather(&mut self, m: &DMatrix<f64>) {
        let (rows, data) = (m.nrows(), m.as_slice());
        let mut n = 0;
        self.filled = 0;
        for j in 0..m.ncols() {
            self.start[j] = n;
            for (i, &v) in data[j * rows..(j + 1) * rows].iter().enumerate() {
                if v != 0.0 {
                    self.row[n] = i;
                    self.val[n] = v;
                    self.col[n] = j;
                    n += 1;
                }
            }
            if n > self.start[j] {
                self.nonempty[self.filled] = j;
                self.filled += 1;
            }
        }
        self.start[m.ncols()] = n;
    }

    /// Column j's row indices and values.
    #[inline(always)]
    fn col(&self, j: usize) -> (&[usize], &[f64]) {
        let r = self.start[j]..self.start[j + 1];
        (&self.row[r.clone()], &self.val[r])
    }

    fn ncols(&self) -> usize {
        self.start.len() - 1
    }

    /// The entries in column order: (row, column, value).
    #[inline(always)]
    fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        let n = self.start[self.ncols()];
        self.row[..n]
            .iter()
            .zip(&self.col[..n])
            .zip(&self.val[..n])
            .map(|((&i, &j), &v)| (i, j, v))
    }

    /// The columns with an entry among the first `n`.
    #[inline(always)]
    fn nonempty_below(&self, n: usize) -> impl Iterator<Item = usize> + '_ {
        self.nonempty[..self.filled]
            .iter()
            .copied()
            .take_while(move |&j| j < n)
    }

    /// Column `dest(j)` of `out` (rows r0..r0 + d.rows) ← D M[:, j] for every
    /// column j of M, D a block with M's rows as columns.
    #[inline(always)]
    pub(super) fn left_mul(
        &self,
        d: Block<'_>,
        out: &mut DMatrix<f64>,
        r0: usize,
        dest: impl Fn(usize) -> usize,
    ) {
        for j in 0..self.ncols() {
            let y = col_mut(out, r0, dest(j), d.rows);
            y.fill(0.0);
            let (rows, vals) = self.col(j);
            for (&r, &v) in rows.iter().zip(vals) {
                axpy(y, v, d.col(r));
            }
        }
    }

    /// H ← H + Mᵀ Y for the symmetric product Mᵀ Y (Y = S M, S symmetric):
    /// each entry of its lower triangle is summed once and added to both
    /// halves of H, so H keeps its own (a)symmetry. Row i of the triangle is
    /// summed as axpys of the rows of Y (the columns of `yt` ← Yᵀ) into `g`,
    /// which adds each entry's terms in the order of column i's entries, as
    /// a dot product would; the columns of M without entries are skipped.
    #[inline(always)]
    pub(super) fn add_gram(
        &self,
        y: &DMatrix<f64>,
        yt: &mut DMatrix<f64>,
        g: &mut [f64],
        h: &mut DMatrix<f64>,
    ) {
        let (ly, lt, lh) = (y.nrows(), yt.nrows(), h.nrows());
        let (y, yt, h) = (y.as_slice(), yt.as_mut_slice(), h.as_mut_slice());
        let nonempty = &self.nonempty[..self.filled];
        for &j in nonempty {
            for (r, &v) in y[j * ly..(j + 1) * ly].iter().enumerate() {
                yt[r * lt + j] = v;
            }
        }
        for (a, &i) in nonempty.iter().enumerate() {
            let (rows, vals) = self.col(i);
            let g = &mut g[..=i];
            g.fill(0.0);
            for (&r, &v) in rows.iter().zip(vals) {
                axpy(g, v, &yt[r * lt..r * lt + i + 1]);
            }
            let hi = &mut h[i * lh..i * lh + i + 1];
            for &j in &nonempty[..a] {
                hi[j] += g[j];
            }
            for &j in &nonempty[..=a] {
                h[j * lh + i] += g[j];
            }
        }
    }
}

impl Products for SparseColumns {
    /// y ← y + M x (x has every column), each entry of y adding its terms
    /// in column order.
    #[inline(always)]
    fn mul(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(x.len(), self.ncols());
        for (i, j, v) in self.entries() {
            y[i] += v * x[j];
        }
    }

    /// y ← y + Mᵀ x over the first y.len() columns.
    #[inline(always)]
    fn tr_mul(&self, x: &[f64], y: &mut [f64]) {
        for j in self.nonempty_below(y.len()) {
            let (rows, vals) = self.col(j);
            y[j] += rows.iter().zip(vals).fold(0.0, |s, (&i, &v)| s + v * x[i]);
        }
    }

    /// y ← y + M x and w ← w + |M| |x| (x has every column).
    #[inline(always)]
    fn mul_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        debug_assert_eq!(x.len(), self.ncols());
        for (i, j, v) in self.entries() {
            y[i] += v * x[j];
            w[i] += v.abs() * x[j].abs();
        }
    }

    /// y ← y + Mᵀ x and w ← w + |M|ᵀ |x| over the first y.len() columns.
    #[inline(always)]
    fn tr_mul_abs(&self, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        for j in self.nonempty_below(y.len()) {
            let (rows, vals) = self.col(j);
            let (mut s, mut a) = (0.0, 0.0);
            for (&i, &v) in rows.iter().zip(vals) {
                s += v * x[i];
                a += v.abs() * x[i].abs();
            }
            y[j] += s;
            w[j] += a;
        }
    }
}
