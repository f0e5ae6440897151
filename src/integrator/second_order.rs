//! ∇²_z(λᵀF) of one RK4 step by the second-order adjoint of the module docs:
//! the forward pass is the first-order one ([`Rk4::propagate`]) recording every
//! stage, then a reverse pass for the stage adjoints k̄_j and the contraction
//! Σ_j Y_jᵀ W_j Y_j with W_j = Σ_c k̄_{j,c} ∇²f_c(y_j, u) from the model.

// Index loops mirror the maths (stages, rows, columns of several arrays at once).
#![allow(clippy::needless_range_loop)]

use super::first_order::StageRecord;
use super::{Rk4, Rk4Workspace, rk4};
use crate::model::Dynamics;
use nalgebra::DMatrix;

/// Scratch memory for [`Rk4::step_hessian`] (allocated once).
pub struct Rk4HessianWorkspace<W> {
    /// The first-order workspace (its model workspace is used for ∇²f too).
    first: Rk4Workspace<W>,
    /// Stage inputs y_j (4M × nx).
    y: Vec<Vec<f64>>,
    /// ∂y_j/∂z (nx × nz) for every stage evaluation.
    s: Vec<DMatrix<f64>>,
    /// ∂f/∂x at y_j.
    a: Vec<DMatrix<f64>>,
    kbar: Vec<Vec<f64>>,
    w: DMatrix<f64>,
    yfull: DMatrix<f64>,
    tmp: DMatrix<f64>,
    tmp_t: DMatrix<f64>,
    xbar: Vec<f64>,
    ybar: Vec<f64>,
    /// Non-zeros (row, column, value) of the current Y_j: it is mostly
    /// structural zeros (the arm rows are a double integrator), which the
    /// products skip.
    nz_y: Vec<(usize, usize, f64)>,
}

impl Rk4 {
    /// Scratch memory of [`Rk4::step_hessian`] for `model` (and this M).
    pub fn hessian_workspace<D: Dynamics>(&self, model: &D) -> Rk4HessianWorkspace<D::Workspace> {
        let (nx, nu) = (model.nx(), model.nu());
        let nz = nx + nu;
        let m = 4 * self.substeps;
        Rk4HessianWorkspace {
            first: self.workspace(model),
            y: vec![vec![0.0; nx]; m],
            s: (0..m).map(|_| DMatrix::zeros(nx, nz)).collect(),
            a: (0..m).map(|_| DMatrix::zeros(nx, nx)).collect(),
            kbar: vec![vec![0.0; nx]; m],
            w: DMatrix::zeros(nz, nz),
            yfull: DMatrix::zeros(nz, nz),
            tmp: DMatrix::zeros(nz, nz),
            tmp_t: DMatrix::zeros(nz, nz),
            xbar: vec![0.0; nx],
            ybar: vec![0.0; nx],
            nz_y: Vec::with_capacity(nz * nz),
        }
    }

    /// ∇²_z(λᵀF)(x, u), z = (x, u), added to `out` ((nx+nu)×(nx+nu), full
    /// symmetric); `lambda` has nx entries. Returns false if the model has no
    /// second derivatives ([`Dynamics::hessian_contraction`]).
    ///
    /// # Panics
    /// If the lengths do not match the model and M the workspace was built for.
    #[allow(clippy::too_many_arguments)]
    pub fn step_hessian<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Rk4HessianWorkspace<D::Workspace>,
        x: &[f64],
        u: &[f64],
        lambda: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let (nx, nu) = (model.nx(), model.nu());
        let nz = nx + nu;
        ws.first.check(x.len(), u.len(), lambda.len());
        assert!(
            ws.y.len() == 4 * self.substeps && out.shape() == (nz, nz),
            "Rk4::step_hessian: workspace for {} stages and out {:?}, expected {} and ({nz}, {nz}); \
             build the workspace with this integrator",
            ws.y.len(),
            out.shape(),
            4 * self.substeps
        );
        let hs = self.substep_length();
        // Forward pass: stage inputs, model Jacobians and input sensitivities.
        let (y, s, a) = (&mut ws.y, &mut ws.s, &mut ws.a);
        self.propagate(model, &mut ws.first, x, u, |rec: StageRecord<'_>| {
            y[rec.j].copy_from_slice(rec.state);
            a[rec.j].copy_from(rec.dfdx);
            for (c, col) in s[rec.j].as_mut_slice().chunks_exact_mut(nx).enumerate() {
                for (r, v) in col.iter_mut().enumerate() {
                    *v = rec.sensitivity[r * rec.lanes + c / 4][c % 4];
                }
            }
        });
        // Reverse pass: adjoints k̄_j of every stage output.
        ws.xbar.copy_from_slice(lambda);
        for m in (0..self.substeps).rev() {
            let base = 4 * m;
            for st in 0..4 {
                for i in 0..nx {
                    ws.kbar[base + st][i] = hs / 6.0 * rk4::WEIGHTS[st] * ws.xbar[i];
                }
            }
            for st in (0..4).rev() {
                let j = base + st;
                // ȳ_j = A_jᵀ k̄_j
                ws.ybar.fill(0.0);
                for r in 0..nx {
                    let kb = ws.kbar[j][r];
                    if kb != 0.0 {
                        for c in 0..nx {
                            ws.ybar[c] += ws.a[j][(r, c)] * kb;
                        }
                    }
                }
                for i in 0..nx {
                    ws.xbar[i] += ws.ybar[i];
                }
                if st > 0 {
                    for i in 0..nx {
                        ws.kbar[j - 1][i] += hs * rk4::NODES[st] * ws.ybar[i];
                    }
                }
            }
        }
        // Σ_j Y_jᵀ W_j Y_j
        ws.yfull.fill(0.0);
        for c in 0..nu {
            ws.yfull[(nx + c, nx + c)] = 1.0;
        }
        for j in 0..4 * self.substeps {
            if !model.hessian_contraction(&mut ws.first.model, &ws.y[j], u, &ws.kbar[j], &mut ws.w)
            {
                return false;
            }
            ws.yfull.view_mut((0, 0), (nx, nz)).copy_from(&ws.s[j]);
            collect_nonzeros(&ws.yfull, &mut ws.nz_y);
            // T = W Y, then out += Tᵀ Y (= Yᵀ W Y, W symmetric), both over the
            // non-zeros of Y and as contiguous column updates (column-major storage).
            ws.tmp.fill(0.0);
            let w = ws.w.as_slice();
            let t = ws.tmp.as_mut_slice();
            for &(r, c, y) in &ws.nz_y {
                for (ti, wi) in t[c * nz..(c + 1) * nz]
                    .iter_mut()
                    .zip(&w[r * nz..(r + 1) * nz])
                {
                    *ti += y * wi;
                }
            }
            ws.tmp_t.tr_copy_from(&ws.tmp);
            let tt = ws.tmp_t.as_slice();
            let o = out.as_mut_slice();
            for &(r, c, y) in &ws.nz_y {
                for (oi, ti) in o[c * nz..(c + 1) * nz]
                    .iter_mut()
                    .zip(&tt[r * nz..(r + 1) * nz])
                {
                    *oi += y * ti;
                }
            }
        }
        true
    }
}

/// The non-zero entries of `m` as (row, column, value), into a preallocated list.
fn collect_nonzeros(m: &DMatrix<f64>, out: &mut Vec<(usize, usize, f64)>) {
    out.clear();
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            let v = m[(r, c)];
            if v != 0.0 {
                out.push((r, c, v));
            }
        }
    }
}
