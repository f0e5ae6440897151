//! One RK4 stage of the sensitivity propagation, on rows stored as 4-wide lanes
//! over the lanes each row can fill.
//!
//! Rows of the nx×(nx+nu) sensitivity matrices are padded to whole lanes of
//! four f64 and every kernel copies a lane in, computes, and writes it out, so
//! the loops vectorise without alias checks (AVX2 when available).
//!
//! # Storage
//! The columns z = (x, u) are stored in the order of [`Plan::slot`]: stably
//! sorted by the first row of S = ∂F/∂z in which they are structurally
//! non-zero (the saturated structure recursion, valid for every number of
//! substeps). For a model whose states drive one another in chains (q ← q̇ ← u)
//! each row's non-zeros then sit in a few consecutive lanes, [lo, hi), and
//! every kernel runs over those lanes only; the lanes outside are structurally
//! zero in every buffer at every stage, so they are never written (they stay
//! at the zeros of the allocation). The arithmetic per entry and its order are
//! those of the dense propagation, so the values are the same.

use crate::model::DoubleIntegrator;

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

/// One structural non-zero A[r, c] of a row's ∂k_r = Σ_c A[r, c] ∂X_c + B_r.
#[derive(Debug, Clone, Copy)]
struct Term {
    /// A[r, c] in A's column-major storage.
    value: usize,
    /// Where column c is stored in a row (∂X = [I | 0] at the first stage).
    slot: usize,
    /// First lane of row c of ∂X.
    row: usize,
    /// First lane of row c of ∂X that the product reads.
    src: usize,
    /// The lanes [lo, hi) of the product: row c's within row r's.
    lo: usize,
    hi: usize,
}

/// Row r of the propagation: its lanes and its terms.
#[derive(Debug, Clone, Copy)]
struct RowPlan {
    /// The lanes [lo, hi) that hold row r's structural non-zeros.
    lo: usize,
    hi: usize,
    /// `terms[t0..t1]`: the non-zeros of A's row r, by column.
    t0: usize,
    t1: usize,
    /// `inputs[i0..i1]`: the non-zeros of B's row r, by column.
    i0: usize,
    i1: usize,
}

/// The propagation's storage order and per-row work, derived once from the
/// model's declared Jacobian pattern.
pub(super) struct Plan {
    nx: usize,
    /// Lanes per row.
    pub wl: usize,
    /// Storage position (within a row, in f64) of column c of z = (x, u).
    pub slot: Vec<usize>,
    rows: Vec<RowPlan>,
    terms: Vec<Term>,
    /// (B[r, j] in B's column-major storage, storage position of column nx + j).
    inputs: Vec<(usize, usize)>,
    /// The rows by how a stage treats them (every row in one list per stage).
    scaled: Vec<ScaledRow>,
    sparse: Vec<SparseRow>,
    general: Vec<usize>,
    /// The first stage of an interval (∂X = [I | 0]): every row sparse.
    identity: Vec<SparseRow>,
    /// Entries of the sparse rows: (from B, index in A or B, flattened position).
    entries: Vec<(bool, usize, usize)>,
    /// One row of zero lanes.
    zeros: Vec<Lane>,
    /// The rows of a declared double integrator, in closed form (then left
    /// out of the lists above), and the other rows.
    arm: Option<ArmRows>,
    lane_rows: Vec<usize>,
}

/// The rows p_j, v_j of a double integrator (ẋ[p_j] = x[v_j], ẋ[v_j] =
/// u[i_j], coefficient one; [`crate::model::Dynamics::double_integrator`]):
/// their only non-zeros in ∂X, ∂k and S are at the columns (p_j, v_j, i_j)
/// and (v_j, i_j), with the same five values for every j. A stage computes
/// the five once, by the arithmetic the lanes would do, and stores them into
/// every j's entries, so the other rows' products still read them there.
#[derive(Debug, Clone)]
struct ArmRows {
    /// Per j: the flattened positions of ∂X[p_j, p_j], ∂X[p_j, v_j],
    /// ∂X[p_j, i_j], ∂X[v_j, v_j], ∂X[v_j, i_j].
    at: Vec<[usize; 5]>,
    /// A[p_0, v_0] and B[v_0, i_0] in their column-major storage.
    a_value: usize,
    b_value: usize,
}

/// A row with one term of A and none of B: ∂k_r = A[r, c] ∂X_c.
#[derive(Debug, Clone, Copy)]
struct ScaledRow {
    /// Its lanes [at, at + len) and row c's over the same columns, from `src`.
    at: usize,
    len: usize,
    src: usize,
    /// A[r, c] in A's column-major storage.
    value: usize,
}

/// A row whose ∂k has the entries `entries[e0..e1]` only.
#[derive(Debug, Clone, Copy)]
struct SparseRow {
    at: usize,
    len: usize,
    e0: usize,
    e1: usize,
}

impl Plan {
    /// The plan for nx states, nu inputs, the Jacobian pattern `a`, `b` and
    /// the row-major nx×(nx+nu) structure `s` of S = ∂F/∂z that holds every
    /// stage's ∂X, ∂k, Σ b_i ∂k_i (for any number of substeps).
    pub fn new(
        nx: usize,
        nu: usize,
        (a, b): (&RowPattern, &RowPattern),
        s: &[bool],
        arm: Option<DoubleIntegrator>,
    ) -> Self {
        let nz = nx + nu;
        let wl = lanes(nx, nu);
        let arm = arm.filter(|arm| is_double_integrator(arm, nx, nu, (a, b), s));
        let in_arm = |r: usize| {
            arm.is_some_and(|d| (d.position..d.position + d.n).contains(&r))
                || arm.is_some_and(|d| (d.velocity..d.velocity + d.n).contains(&r))
        };
        let first_row = |c: usize| (0..nx).find(|&r| s[r * nz + c]).unwrap_or(nx);
        let mut order: Vec<usize> = (0..nz).collect();
        order.sort_by_key(|&c| first_row(c));
        let mut slot = vec![0; nz];
        for (p, &c) in order.iter().enumerate() {
            slot[c] = p;
        }
        let hull: Vec<(usize, usize)> = (0..nx)
            .map(|r| {
                let mut slots = (0..nz).filter(|&c| s[r * nz + c]).map(|c| slot[c] / 4);
                let first = slots.next();
                let (lo, hi) = slots.fold(first.map_or((0, 0), |l| (l, l + 1)), |(lo, hi), l| {
                    (lo.min(l), hi.max(l + 1))
                });
                (lo, hi)
            })
            .collect();
        let (mut rows, mut terms, mut inputs) = (Vec::new(), Vec::new(), Vec::new());
        for (r, &(lo, hi)) in hull.iter().enumerate() {
            let t0 = terms.len();
            for &c in a.row(r) {
                let (clo, chi) = hull[c];
                let (tlo, thi) = (lo.max(clo), hi.min(chi).max(lo.max(clo)));
                terms.push(Term {
                    value: c * nx + r,
                    slot: slot[c],
                    row: c * wl,
                    src: c * wl + tlo,
                    lo: tlo,
                    hi: thi,
                });
            }
            let i0 = inputs.len();
            inputs.extend(b.row(r).iter().map(|&j| (j * nx + r, slot[nx + j])));
            rows.push(RowPlan {
                lo,
                hi,
                t0,
                t1: terms.len(),
                i0,
                i1: inputs.len(),
            });
        }
        let (mut scaled, mut sparse, mut general, mut identity, mut entries) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (r, row) in rows.iter().enumerate() {
            if in_arm(r) {
                continue;
            }
            let (at, len) = (r * wl + row.lo, row.hi - row.lo);
            let (terms, inputs) = (&terms[row.t0..row.t1], &inputs[row.i0..row.i1]);
            let flat = |p: usize| 4 * wl * r + p;
            let e0 = entries.len();
            entries.extend(terms.iter().map(|t| (false, t.value, flat(t.slot))));
            entries.extend(inputs.iter().map(|&(v, p)| (true, v, flat(p))));
            identity.push(SparseRow {
                at,
                len,
                e0,
                e1: entries.len(),
            });
            match (terms, inputs) {
                ([], _) => {
                    let e0 = entries.len();
                    entries.extend(inputs.iter().map(|&(v, p)| (true, v, flat(p))));
                    sparse.push(SparseRow {
                        at,
                        len,
                        e0,
                        e1: entries.len(),
                    });
                }
                ([t], []) => scaled.push(ScaledRow {
                    at,
                    len,
                    src: t.row + row.lo,
                    value: t.value,
                }),
                _ => general.push(r),
            }
        }
        Self {
            nx,
            wl,
            rows,
            terms,
            inputs,
            scaled,
            sparse,
            general,
            identity,
            entries,
            zeros: vec![[0.0; 4]; wl],
            arm: arm.map(|d| ArmRows {
                at: (0..d.n)
                    .map(|j| {
                        let (p, v, i) = (d.position + j, d.velocity + j, nx + d.input + j);
                        let flat = |r: usize, c: usize| 4 * wl * r + slot[c];
                        [flat(p, p), flat(p, v), flat(p, i), flat(v, v), flat(v, i)]
                    })
                    .collect(),
                a_value: d.velocity * nx + d.position,
                b_value: d.input * nx + d.velocity,
            }),
            lane_rows: (0..nx).filter(|&r| !in_arm(r)).collect(),
            slot,
        }
    }

    /// Index of entry (r, c) of a sensitivity matrix in its flattened lanes.
    pub fn offset(&self, r: usize, c: usize) -> usize {
        4 * self.wl * r + self.slot[c]
    }

    /// S = [I | 0] into `s` (whose other entries are zero).
    pub fn set_identity(&self, s: &mut [Lane]) {
        for r in 0..self.nx {
            let (lo, hi) = (self.rows[r].lo, self.rows[r].hi);
            s[r * self.wl + lo..r * self.wl + hi].fill([0.0; 4]);
        }
        let flat = s.as_flattened_mut();
        for r in 0..self.nx {
            flat[self.offset(r, r)] = 1.0;
        }
    }
}

/// Whether `arm` fits the pattern: rows p_j depend on v_j alone and rows v_j
/// on i_j alone, and S (`s`, row-major nx×(nx+nu)) has no other non-zeros
/// in them than at (p_j, v_j, i_j) and (v_j, i_j).
fn is_double_integrator(
    arm: &DoubleIntegrator,
    nx: usize,
    nu: usize,
    (a, b): (&RowPattern, &RowPattern),
    s: &[bool],
) -> bool {
    let DoubleIntegrator {
        n,
        position: p,
        velocity: v,
        input,
    } = *arm;
    let nz = nx + nu;
    let disjoint = p + n <= v || v + n <= p;
    if n == 0 || !disjoint || p.max(v) + n > nx || input + n > nu {
        return false;
    }
    (0..n).all(|j| {
        let only = |r: usize, cols: &[usize]| (0..nz).all(|c| !s[r * nz + c] || cols.contains(&c));
        a.row(p + j) == [v + j]
            && b.row(p + j).is_empty()
            && a.row(v + j).is_empty()
            && b.row(v + j) == [input + j]
            && only(p + j, &[p + j, v + j, nx + input + j])
            && only(v + j, &[v + j, nx + input + j])
    })
}

impl ArmRows {
    /// The stage's ∂X_{i+1} = S + c ∂k and Σ b_i ∂k_i of the arm rows from
    /// ∂X (`src`) and S, with ∂k_p = A[p, v] ∂X_v and ∂k_v = B[v, i] e_i:
    /// entry for entry what [`sweep`] and [`sweep_sparse`] compute for them.
    #[inline(always)]
    fn stage(
        &self,
        w: Weights,
        (a, b): (&[f64], &[f64]),
        (src, s): (&[Lane], &[Lane]),
        next: &mut [Lane],
        acc: &mut [Lane],
    ) {
        let at0 = self.at[0];
        let (src, s) = (src.as_flattened(), s.as_flattened());
        let (next, acc) = (next.as_flattened_mut(), acc.as_flattened_mut());
        let x = at0.map(|p| src[p]);
        let scale = a[self.a_value];
        let scaled = |v: f64| if scale == 1.0 { v } else { scale * v };
        // ∂X_v is zero at column p.
        let k = [
            scaled(0.0),
            scaled(x[3]),
            scaled(x[4]),
            0.0,
            b[self.b_value],
        ];
        let (wb, wc) = (w.b, w.c);
        if w.stage < 3 {
            let n: [f64; 5] = std::array::from_fn(|e| s[at0[e]] + wc * k[e]);
            for at in &self.at {
                for e in 0..5 {
                    next[at[e]] = n[e];
                }
            }
        }
        for e in 0..5 {
            acc[at0[e]] = if w.stage == 0 {
                k[e]
            } else {
                acc[at0[e]] + wb * k[e]
            };
        }
    }

    /// S += f · Σ b_i ∂k_i for the arm rows (as [`axpy`]).
    #[inline(always)]
    fn finish(&self, s: &mut [Lane], f: f64, acc: &[Lane]) {
        let at0 = self.at[0];
        let (s, acc) = (s.as_flattened_mut(), acc.as_flattened());
        let v: [f64; 5] = std::array::from_fn(|e| s[at0[e]] + f * acc[at0[e]]);
        for at in &self.at {
            for e in 0..5 {
                s[at[e]] = v[e];
            }
        }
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

/// The stage's weight b_i and next node c_{i+1} δ, and which updates it makes.
#[derive(Clone, Copy)]
struct Weights {
    stage: usize,
    b: f64,
    c: f64,
}

/// One row's ∂X_{i+1} = S + c ∂k and Σ b_i ∂k_i from its ∂k lanes `k` (the
/// lanes of the row; `scale` multiplies them first unless it is one).
#[inline(always)]
fn sweep(w: Weights, scale: f64, k: &[Lane], s: &[Lane], next: &mut [Lane], acc: &mut [Lane]) {
    // The scale test once per row, not per lane.
    if scale == 1.0 {
        sweep_scaled::<true>(w, scale, k, s, next, acc);
    } else {
        sweep_scaled::<false>(w, scale, k, s, next, acc);
    }
}

#[inline(always)]
fn sweep_scaled<const UNIT: bool>(
    w: Weights,
    scale: f64,
    k: &[Lane],
    s: &[Lane],
    next: &mut [Lane],
    acc: &mut [Lane],
) {
    let scaled = |x: &Lane| if UNIT { *x } else { x.map(|v| scale * v) };
    let (b, c) = (w.b, w.c);
    let lanes = k.iter().zip(s).zip(next.iter_mut().zip(acc.iter_mut()));
    match w.stage {
        0 => lanes.for_each(|((x, s), (n, a))| {
            let x = scaled(x);
            *n = std::array::from_fn(|e| s[e] + c * x[e]);
            *a = x;
        }),
        3 => lanes.for_each(|((x, _), (_, a))| {
            let (x, y) = (scaled(x), *a);
            *a = std::array::from_fn(|e| y[e] + b * x[e]);
        }),
        _ => lanes.for_each(|((x, s), (n, a))| {
            let (x, y) = (scaled(x), *a);
            *n = std::array::from_fn(|e| s[e] + c * x[e]);
            *a = std::array::from_fn(|e| y[e] + b * x[e]);
        }),
    }
}

/// One row whose ∂k has only the entries (flattened position, value) of
/// `entries`: ∂X_{i+1} = S + c ∂k and Σ b_i ∂k_i over the row's lanes `lanes`
/// with ∂k = 0 (from `zeros`), then entry by entry.
#[inline(always)]
fn sweep_sparse(
    w: Weights,
    lanes: std::ops::Range<usize>,
    entries: impl Iterator<Item = (usize, f64)> + Clone,
    zeros: &[Lane],
    s: &[Lane],
    next: &mut [Lane],
    acc: &mut [Lane],
) {
    let k = &zeros[..lanes.len()];
    sweep(
        w,
        1.0,
        k,
        &s[lanes.clone()],
        &mut next[lanes.clone()],
        &mut acc[lanes],
    );
    let (s, next, acc) = (
        s.as_flattened(),
        next.as_flattened_mut(),
        acc.as_flattened_mut(),
    );
    for (p, v) in entries {
        if w.stage < 3 {
            next[p] = s[p] + w.c * v;
        }
        acc[p] = if w.stage == 0 { v } else { acc[p] + w.b * v };
    }
}

/// [`sweep_sparse`] for `rows`, their entries' values from A and B.
#[inline(always)]
fn sparse_rows(
    w: Weights,
    plan: &Plan,
    rows: &[SparseRow],
    (a, b): (&[f64], &[f64]),
    s: &[Lane],
    next: &mut [Lane],
    acc: &mut [Lane],
) {
    for row in rows {
        let entries = plan.entries[row.e0..row.e1]
            .iter()
            .map(|&(from_b, v, p)| (p, if from_b { b[v] } else { a[v] }));
        let lanes = row.at..row.at + row.len;
        sweep_sparse(w, lanes, entries, &plan.zeros, s, next, acc);
    }
}

/// One stage, row by row over each row's lanes: ∂k_r = A_r ∂X + [0 | B_r]
/// over the structural non-zeros (A, B column-major), then the next stage's
/// ∂X_r = S_r + c_{i+1} δ ∂k_r and the weighted sum Σ b_i ∂k_i. A row with
/// one term of A and none of B (∂k_r a multiple of one row of ∂X), a row
/// without terms of A and the first stage of an interval (∂X = [I | 0]: ∂k
/// has the entries of A and B only) skip the one-row scratch; the rows are
/// grouped by these kinds once ([`Plan`]).
pub(super) struct Stage<'a> {
    pub plan: &'a Plan,
    pub a_values: &'a [f64],
    pub b_values: &'a [f64],
    /// ∂X of this stage.
    pub src: &'a [Lane],
    /// S at the start of the substep.
    pub s: &'a [Lane],
    pub ds_next: &'a mut [Lane],
    pub dacc: &'a mut [Lane],
    /// Scratch for ∂k_r (one row).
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
        let Self {
            plan,
            a_values,
            b_values,
            src,
            s,
            ds_next,
            dacc,
            dk,
            stage,
            b,
            next_c: c,
            identity,
        } = self;
        let w = Weights { stage, b, c };
        let values = (a_values, b_values);
        if let Some(arm) = &plan.arm {
            arm.stage(w, values, (src, s), ds_next, dacc);
        }
        if identity {
            sparse_rows(w, plan, &plan.identity, values, s, ds_next, dacc);
            return;
        }
        sparse_rows(w, plan, &plan.sparse, values, s, ds_next, dacc);
        for row in &plan.scaled {
            let lanes = row.at..row.at + row.len;
            let x = &src[row.src..row.src + row.len];
            let (s, next, acc) = (
                &s[lanes.clone()],
                &mut ds_next[lanes.clone()],
                &mut dacc[lanes],
            );
            sweep(w, a_values[row.value], x, s, next, acc);
        }
        let wl = plan.wl;
        let dk = &mut dk[..wl];
        for &r in &plan.general {
            let row = &plan.rows[r];
            let (lo, hi) = (row.lo, row.hi);
            let lanes = r * wl + lo..r * wl + hi;
            let (s, next, acc) = (
                &s[lanes.clone()],
                &mut ds_next[lanes.clone()],
                &mut dacc[lanes],
            );
            // The first term over the row's lanes (as the dense product's
            // first scale), the others over their lanes unless zero.
            let terms = &plan.terms[row.t0..row.t1];
            if let Some(t) = terms.first() {
                let a = a_values[t.value];
                let x = &src[t.row + lo..t.row + hi];
                dk[lo..hi]
                    .iter_mut()
                    .zip(x)
                    .for_each(|(d, x)| *d = x.map(|v| a * v));
            } else {
                dk[lo..hi].copy_from_slice(&plan.zeros[lo..hi]);
            }
            for t in terms.iter().skip(1) {
                let a = a_values[t.value];
                if a == 0.0 {
                    continue;
                }
                // Most products span one or two lanes: without a loop.
                let lane = |d: &mut Lane, x: &Lane| *d = std::array::from_fn(|e| d[e] + a * x[e]);
                match t.hi - t.lo {
                    0 => {}
                    1 => lane(&mut dk[t.lo], &src[t.src]),
                    2 => {
                        lane(&mut dk[t.lo], &src[t.src]);
                        lane(&mut dk[t.lo + 1], &src[t.src + 1]);
                    }
                    n => axpy(&mut dk[t.lo..t.hi], a, &src[t.src..t.src + n]),
                }
            }
            let flat = dk.as_flattened_mut();
            for &(v, p) in &plan.inputs[row.i0..row.i1] {
                flat[p] += b_values[v];
            }
            sweep(w, 1.0, &dk[lo..hi], s, next, acc);
        }
    }
}

/// S += f · Σ b_i ∂k_i at the end of a substep, over each row's lanes.
pub(super) fn finish_substep(plan: &Plan, s: &mut [Lane], f: f64, dacc: &[Lane], simd: bool) {
    #[inline(always)]
    fn body(plan: &Plan, s: &mut [Lane], f: f64, dacc: &[Lane]) {
        let wl = plan.wl;
        for &r in &plan.lane_rows {
            let row = &plan.rows[r];
            let lanes = r * wl + row.lo..r * wl + row.hi;
            axpy(&mut s[lanes.clone()], f, &dacc[lanes]);
        }
        if let Some(arm) = &plan.arm {
            arm.finish(s, f, dacc);
        }
    }
    #[cfg(target_arch = "x86_64")]
    if simd {
        #[target_feature(enable = "avx2,fma")]
        fn avx2(plan: &Plan, s: &mut [Lane], f: f64, dacc: &[Lane]) {
            body(plan, s, f, dacc);
        }
        // SAFETY: as in `Stage::run`.
        unsafe { avx2(plan, s, f, dacc) };
        return;
    }
    let _ = simd;
    body(plan, s, f, dacc);
}
