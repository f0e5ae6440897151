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

/// Scratch memory for [`Rk4::step_hessian`] (allocated once), with the
/// structure of the stages derived from the model's declared patterns.
pub struct Rk4HessianWorkspace<W> {
    /// The first-order workspace (its model workspace is used for ∇²f too).
    first: Rk4Workspace<W>,
    /// Some variable of z appears in the model's curvature
    /// ([`Dynamics::hessian_pattern`]); if not, ∇²(λᵀF) = 0.
    curved: bool,
    /// Stage inputs y_j (4M × nx).
    y: Vec<Vec<f64>>,
    /// Structural non-zeros (row, column) of A = ∂f/∂x, by rows, and their
    /// values at every stage.
    a_entries: Vec<(usize, usize)>,
    a: Vec<Vec<f64>>,
    /// Per stage j: the structural non-zeros (row, column) of
    /// Y_j = ∂(y_j, u)/∂z in rows of curved variables only (the others meet a
    /// zero row and column of W_j), column by column; and their values.
    y_entries: Vec<Vec<(usize, usize)>>,
    y_values: Vec<Vec<f64>>,
    kbar: Vec<Vec<f64>>,
    w: DMatrix<f64>,
    tmp: DMatrix<f64>,
    tmp_t: DMatrix<f64>,
    /// Lower triangle of Σ_j Y_jᵀ W_j Y_j.
    acc: DMatrix<f64>,
    xbar: Vec<f64>,
    ybar: Vec<f64>,
}

impl Rk4 {
    /// Scratch memory of [`Rk4::step_hessian`] for `model` (and this M).
    pub fn hessian_workspace<D: Dynamics>(&self, model: &D) -> Rk4HessianWorkspace<D::Workspace> {
        let (nx, nu) = (model.nx(), model.nu());
        let nz = nx + nu;
        let m = 4 * self.substeps;
        let mut curved_var = vec![false; nz];
        for (i, j) in model.hessian_pattern() {
            if i < nz && j < nz {
                curved_var[i] = true;
                curved_var[j] = true;
            }
        }
        let jac = model.jacobian_pattern();
        let mut a_entries: Vec<(usize, usize)> = jac
            .dfdx
            .iter()
            .copied()
            .filter(|&(r, c)| r < nx && c < nx)
            .collect();
        a_entries.sort_unstable();
        a_entries.dedup();
        let mut y_entries = vec![Vec::new(); m];
        self.sensitivity_structure(nx, nu, &jac, |j, dx| {
            let e: &mut Vec<(usize, usize)> = &mut y_entries[j];
            for c in 0..nz {
                e.extend(
                    (0..nx)
                        .filter(|&r| curved_var[r] && dx[r * nz + c])
                        .map(|r| (r, c)),
                );
                // The u rows of Y are [0 | I].
                if c >= nx && curved_var[c] {
                    e.push((c, c));
                }
            }
        });
        let y_values = y_entries
            .iter()
            .map(|e| {
                e.iter()
                    .map(|&(r, _)| if r >= nx { 1.0 } else { 0.0 })
                    .collect()
            })
            .collect();
        Rk4HessianWorkspace {
            first: self.workspace(model),
            curved: curved_var.iter().any(|&v| v),
            y: vec![vec![0.0; nx]; m],
            a: vec![vec![0.0; a_entries.len()]; m],
            a_entries,
            y_entries,
            y_values,
            kbar: vec![vec![0.0; nx]; m],
            w: DMatrix::zeros(nz, nz),
            tmp: DMatrix::zeros(nz, nz),
            tmp_t: DMatrix::zeros(nz, nz),
            acc: DMatrix::zeros(nz, nz),
            xbar: vec![0.0; nx],
            ybar: vec![0.0; nx],
        }
    }

    /// ∇²_z(λᵀF)(x, u), z = (x, u), added to `out` ((nx+nu)×(nx+nu), full
    /// symmetric); `lambda` has nx entries. Returns false if the model has no
    /// second derivatives ([`Dynamics::hessian_contraction`]).
    ///
    /// Only the structure that can carry curvature is visited: the non-zeros of
    /// A_j and of Y_j in the rows of the variables of the model's
    /// [`Dynamics::hessian_pattern`] (for an affine model nothing at all), and
    /// the lower triangle of the symmetric sum.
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
        if !ws.curved {
            return true;
        }
        let hs = self.substep_length();
        // Forward pass: stage inputs, model Jacobians and input sensitivities.
        let (y, a, a_entries) = (&mut ws.y, &mut ws.a, &ws.a_entries);
        let (y_entries, y_values) = (&ws.y_entries, &mut ws.y_values);
        self.propagate(model, &mut ws.first, x, u, |rec: StageRecord<'_>| {
            y[rec.j].copy_from_slice(rec.state);
            for (v, &(r, c)) in a[rec.j].iter_mut().zip(a_entries) {
                *v = rec.dfdx[(r, c)];
            }
            for (v, &(r, c)) in y_values[rec.j].iter_mut().zip(&y_entries[rec.j]) {
                if r < nx {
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
                for (&(r, c), &av) in ws.a_entries.iter().zip(&ws.a[j]) {
                    let kb = ws.kbar[j][r];
                    if kb != 0.0 {
                        ws.ybar[c] += av * kb;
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
        // Σ_j Y_jᵀ W_j Y_j, lower triangle.
        ws.acc.fill(0.0);
        for j in 0..4 * self.substeps {
            if !model.hessian_contraction(&mut ws.first.model, &ws.y[j], u, &ws.kbar[j], &mut ws.w)
            {
                return false;
            }
            // T = W Y, then acc += Tᵀ Y (= Yᵀ W Y, W symmetric), both over the
            // non-zeros of Y and as contiguous column updates (column-major storage).
            ws.tmp.fill(0.0);
            let w = ws.w.as_slice();
            let t = ws.tmp.as_mut_slice();
            let nzy = ws.y_entries[j].iter().zip(&ws.y_values[j]);
            for (&(r, c), &y) in nzy.clone() {
                for (ti, wi) in t[c * nz..(c + 1) * nz]
                    .iter_mut()
                    .zip(&w[r * nz..(r + 1) * nz])
                {
                    *ti += y * wi;
                }
            }
            ws.tmp_t.tr_copy_from(&ws.tmp);
            let tt = ws.tmp_t.as_slice();
            let o = ws.acc.as_mut_slice();
            for (&(r, c), &y) in nzy {
                for (oi, ti) in o[c * nz + c..(c + 1) * nz]
                    .iter_mut()
                    .zip(&tt[r * nz + c..(r + 1) * nz])
                {
                    *oi += y * ti;
                }
            }
        }
        for c in 0..nz {
            for r in c..nz {
                let v = ws.acc[(r, c)];
                out[(r, c)] += v;
                if r != c {
                    out[(c, r)] += v;
                }
            }
        }
        true
    }
}
