//! Exact first-order sensitivities ∂F/∂x, ∂F/∂u of the RK4 step and their
//! structural non-zeros (the recursion of the module docs).

use super::propagate::{Lane, Plan, RowPattern, Stage, finish_substep};
use super::{Rk4, rk4};
use crate::model::{Dynamics, JacobianPattern};
use nalgebra::DMatrix;

/// Scratch memory for [`Rk4`] with a model (allocated once).
pub struct Rk4Workspace<W> {
    /// The model's own workspace.
    pub model: W,
    nx: usize,
    nu: usize,
    /// State at the start of the current substep.
    pub(super) x: Vec<f64>,
    /// Stage state X_i.
    pub(super) xs: Vec<f64>,
    /// Stage derivative k_i.
    pub(super) k: Vec<f64>,
    /// Σ 6b_i k_i.
    pub(super) acc: Vec<f64>,
    /// ∂f/∂x, ∂f/∂u at the stage.
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    /// Row-major nx×(nx+nu) sensitivities in lanes, columns in the plan's
    /// storage order (rows padded with zeros): substep start, stage state
    /// (current and next), Σ 6b_i ∂k_i; one row of ∂k_i.
    s: Vec<Lane>,
    ds: Vec<Lane>,
    ds_next: Vec<Lane>,
    dacc: Vec<Lane>,
    dk: Vec<Lane>,
    plan: Plan,
    /// The structural non-zeros of S = ∂F/∂(x, u) (for any M) as (index in
    /// ∂F/∂x or ∂F/∂u column-major, index in S's flattened lanes), ∂F/∂x's
    /// first: the other entries of the outputs are zero.
    outputs: Vec<(usize, usize)>,
    /// Where ∂F/∂u's entries start in `outputs`.
    outputs_u: usize,
    /// AVX2 + FMA available (detected once).
    pub(super) simd: bool,
}

impl<W> Rk4Workspace<W> {
    pub(super) fn check(&self, x: usize, u: usize, out: usize) {
        assert!(
            x == self.nx && out == self.nx && u == self.nu,
            "Rk4: x ({x}), u ({u}), x_next ({out}) do not match the model (nx = {}, nu = {}); \
             build the workspace with the same model",
            self.nx,
            self.nu
        );
    }

    /// Where entry (r, c) of a stage's ∂X is in [`StageRecord::sensitivity`]
    /// flattened.
    pub(super) fn sensitivity_offset(&self, r: usize, c: usize) -> usize {
        self.plan.offset(r, c)
    }
}

/// What the forward pass hands to a recorder at every stage j = 4m + i:
/// the stage state X_i, A_i = ∂f/∂x there, and ∂X_i as lanes (entry (r, c)
/// of it flattened at [`Rk4Workspace::sensitivity_offset`]), with the
/// model's workspace right after its evaluation there.
pub(super) struct StageRecord<'a, W> {
    pub j: usize,
    pub model: &'a W,
    pub state: &'a [f64],
    pub dfdx: &'a DMatrix<f64>,
    pub sensitivity: &'a [Lane],
    pub lanes: usize,
}

impl Rk4 {
    /// Scratch memory for `model`.
    pub fn workspace<D: Dynamics>(&self, model: &D) -> Rk4Workspace<D::Workspace> {
        let (nx, nu) = (model.nx(), model.nu());
        let pattern = model.jacobian_pattern();
        let (a, b) = (
            RowPattern::new(nx, nx, &pattern.dfdx),
            RowPattern::new(nx, nu, &pattern.dfdu),
        );
        let structure = saturated_structure(nx, nu, &a, &b);
        let plan = Plan::new(nx, nu, (&a, &b), &structure, model.double_integrator());
        let sens = vec![[0.0; 4]; nx * plan.wl];
        // Column by column, as the outputs are stored.
        let nz = nx + nu;
        let mut outputs: Vec<(usize, usize)> = (0..nz)
            .flat_map(|c| (0..nx).map(move |r| (r, c)))
            .filter(|&(r, c)| structure[r * nz + c])
            .map(|(r, c)| (c * nx + r, plan.offset(r, c)))
            .collect();
        let outputs_u = outputs.partition_point(|&(dst, _)| dst < nx * nx);
        for o in &mut outputs[outputs_u..] {
            o.0 -= nx * nx;
        }
        Rk4Workspace {
            model: model.new_workspace(),
            nx,
            nu,
            x: vec![0.0; nx],
            xs: vec![0.0; nx],
            k: vec![0.0; nx],
            acc: vec![0.0; nx],
            a: DMatrix::zeros(nx, nx),
            b: DMatrix::zeros(nx, nu),
            s: sens.clone(),
            ds: sens.clone(),
            ds_next: sens.clone(),
            dacc: sens,
            dk: vec![[0.0; 4]; plan.wl],
            plan,
            outputs,
            outputs_u,
            simd: crate::simd::available(),
        }
    }

    /// x⁺ = F(x, u) and ∂F/∂x (nx×nx), ∂F/∂u (nx×nu), pre-sized by the caller.
    ///
    /// # Panics
    /// If the lengths or matrix sizes do not match the model the workspace was
    /// built for.
    #[allow(clippy::too_many_arguments)]
    pub fn step_with_sensitivities<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Rk4Workspace<D::Workspace>,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        self.sensitivities_recording(model, ws, x, u, x_next, dfdx, dfdu, |_| {});
    }

    /// [`Rk4::step_with_sensitivities`], handing every stage to `record`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn sensitivities_recording<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Rk4Workspace<D::Workspace>,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
        record: impl FnMut(StageRecord<'_, D::Workspace>),
    ) {
        ws.check(x.len(), u.len(), x_next.len());
        let (nx, nu) = (ws.nx, ws.nu);
        assert!(
            dfdx.shape() == (nx, nx) && dfdu.shape() == (nx, nu),
            "Rk4: sensitivity matrices are {:?} and {:?}, expected ({nx}, {nx}) and ({nx}, {nu})",
            dfdx.shape(),
            dfdu.shape()
        );
        self.propagate(model, ws, x, u, record);
        x_next.copy_from_slice(&ws.x);
        // Row-major S → column-major outputs: zeros, then the structural
        // non-zeros (S is structurally zero elsewhere).
        let (s, (x_part, u_part)) = (ws.s.as_flattened(), ws.outputs.split_at(ws.outputs_u));
        for (out, part) in [(dfdx, x_part), (dfdu, u_part)] {
            let out = out.as_mut_slice();
            out.fill(0.0);
            for &(dst, src) in part {
                out[dst] = s[src];
            }
        }
    }

    /// The forward pass: F(x, u) into `ws.x` and S = ∂F/∂(x, u) into `ws.s`,
    /// handing every stage to `record` (lengths checked by the caller).
    pub(super) fn propagate<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Rk4Workspace<D::Workspace>,
        x: &[f64],
        u: &[f64],
        mut record: impl FnMut(StageRecord<'_, D::Workspace>),
    ) {
        let Rk4Workspace {
            model: mws,
            x: state,
            xs,
            k,
            acc,
            a,
            b,
            s,
            ds,
            ds_next,
            dacc,
            dk,
            plan,
            simd,
            ..
        } = ws;
        let (wl, simd) = (plan.wl, *simd);
        let delta = self.substep_length();
        state.copy_from_slice(x);
        plan.set_identity(s);
        for substep in 0..self.substeps {
            rk4::substep(delta, state, xs, k, acc, |stage, xs, k| {
                // `a` and `b` are zero off the pattern (made so, never written
                // there) and only read on it.
                model.eval_with_pattern_jacobians(mws, xs, u, k, a, b);
                let src: &[Lane] = if stage == 0 { &s[..] } else { &ds[..] };
                record(StageRecord {
                    j: 4 * substep + stage,
                    model: &*mws,
                    state: xs,
                    dfdx: a,
                    sensitivity: src,
                    lanes: wl,
                });
                Stage {
                    plan: &*plan,
                    a_values: a.as_slice(),
                    b_values: b.as_slice(),
                    src,
                    s: &s[..],
                    ds_next: &mut ds_next[..],
                    dacc: &mut dacc[..],
                    dk: &mut dk[..],
                    stage,
                    b: rk4::WEIGHTS[stage],
                    next_c: if stage < 3 {
                        rk4::NODES[stage + 1] * delta
                    } else {
                        0.0
                    },
                    identity: substep == 0 && stage == 0,
                }
                .run(simd);
                std::mem::swap(ds, ds_next);
            });
            finish_substep(plan, s, delta / 6.0, dacc, simd);
        }
    }

    /// Structural non-zeros (row, column) of [∂F/∂x | ∂F/∂u] (columns nx.. are
    /// u), row by row, for a model with nx states, nu inputs and Jacobian
    /// `pattern`: the recursion of the sensitivities on booleans, so an entry
    /// outside it is zero at every (x, u).
    pub fn step_pattern(
        &self,
        nx: usize,
        nu: usize,
        pattern: &JacobianPattern,
    ) -> Vec<(usize, usize)> {
        let nz = nx + nu;
        let s = self.sensitivity_structure(nx, nu, pattern, |_, _| {});
        (0..nx * nz)
            .filter(|&e| s[e])
            .map(|e| (e / nz, e % nz))
            .collect()
    }

    /// The recursion of the sensitivities on booleans (row-major nx×(nx+nu)):
    /// hands the pattern of ∂X_i to `stage(j, ∂X)` at every stage j = 4m + i
    /// and returns the pattern of S = ∂F/∂(x, u).
    pub(super) fn sensitivity_structure(
        &self,
        nx: usize,
        nu: usize,
        pattern: &JacobianPattern,
        mut stage: impl FnMut(usize, &[bool]),
    ) -> Vec<bool> {
        let a = RowPattern::new(nx, nx, &pattern.dfdx);
        let b = RowPattern::new(nx, nu, &pattern.dfdu);
        let mut s = Structure::new(nx, nu);
        for m in 0..self.substeps {
            s.substep(&a, &b, |i, dx| stage(4 * m + i, dx));
        }
        s.s
    }
}

/// The structure of S after as many substeps as it takes to stop growing: it
/// holds the pattern of every stage's ∂X, ∂k and Σ b_i ∂k_i for any M.
fn saturated_structure(nx: usize, nu: usize, a: &RowPattern, b: &RowPattern) -> Vec<bool> {
    let mut s = Structure::new(nx, nu);
    loop {
        let before = s.s.clone();
        s.substep(a, b, |_, _| {});
        if s.s == before {
            return s.s;
        }
    }
}

/// The booleans of the recursion: S, ∂X, ∂k and Σ b_i ∂k_i, row-major
/// nx×(nx+nu).
struct Structure {
    nx: usize,
    nz: usize,
    s: Vec<bool>,
    dx: Vec<bool>,
    dk: Vec<bool>,
    dacc: Vec<bool>,
}

impl Structure {
    /// S = [I | 0].
    fn new(nx: usize, nu: usize) -> Self {
        let nz = nx + nu;
        let mut s = vec![false; nx * nz];
        for i in 0..nx {
            s[i * nz + i] = true;
        }
        let none = vec![false; nx * nz];
        Self {
            nx,
            nz,
            dx: s.clone(),
            s,
            dk: none.clone(),
            dacc: none,
        }
    }

    /// One substep, handing the pattern of ∂X_i to `stage(i, ∂X)`.
    fn substep(&mut self, a: &RowPattern, b: &RowPattern, mut stage: impl FnMut(usize, &[bool])) {
        let (nx, nz) = (self.nx, self.nz);
        let Self {
            s, dx, dk, dacc, ..
        } = self;
        dx.copy_from_slice(s);
        dacc.fill(false);
        for i in 0..4 {
            stage(i, dx);
            // ∂k = A ∂X + [0 | B]
            dk.fill(false);
            for r in 0..nx {
                for &col in a.row(r) {
                    for c in 0..nz {
                        dk[r * nz + c] |= dx[col * nz + c];
                    }
                }
                for &col in b.row(r) {
                    dk[r * nz + nx + col] = true;
                }
            }
            // ∂X_{i+1} = S + c δ ∂k_i, Σ b_i ∂k_i
            for e in 0..nx * nz {
                dx[e] = s[e] | dk[e];
                dacc[e] |= dk[e];
            }
        }
        for e in 0..nx * nz {
            s[e] |= dacc[e];
        }
    }
}
