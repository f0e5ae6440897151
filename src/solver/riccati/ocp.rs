//! The beam-handling OCP ([`crate::ocp::OcpNlp`]) in stagewise form.
//!
//! Stage k < N carries x̃_k = (x_k, w_k) with w_k = u_{k−1} (w_0 = 0) and u_k,
//! so z_k = (x_k, w_k, u_k); the terminal stage carries x̃_N = (x_N, w_N).
//! Dynamics x̃_{k+1} = (F_RK4(x_k, u_k), u_k); stage cost
//! (x_k − x_0)ᵀQ(x_k − x_0) + u_kᵀRu_k + ρ‖u_k − w_k‖² (the last for k ≥ 1);
//! jerk rows u_k − w_k ∈ [−h·j̄, h·j̄] for 1 ≤ k < N. Every component that the
//! transcription fixes by equal bounds (u_0 = u_{N−1} = 0; q̇_N = 0,
//! θ_N = θ*, θ̇_N = 0) becomes an equality row of its stage, and the pose
//! rows p_b(q_N) − p_f, e_O(q_N) join them at N. Substituting w_k = u_{k−1}
//! gives back the transcription's NLP term by term, so both have the same
//! optimum.

// Index loops mirror the maths (stage blocks of several arrays at once).
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, Matrix3xX, Vector3};

use super::StagewiseProblem;
use super::problem::{StageDerivatives, StageDims, StageMultipliers, StageValues};
use crate::integrator::{Rk4, Rk4HessianWorkspace, Rk4Tape, Rk4Workspace};
use crate::kinematics::{Chain, FrameKinematics, orientation_error, orientation_error_jacobian};
use crate::model::Dynamics;
use crate::ocp::{Layout, OcpNlp, Planner, ResolvedTarget, Task, terminal_hessian};
use crate::solver::Nlp;

/// The OCP of a [`Planner`] and [`Task`] as a [`StagewiseProblem`], built
/// next to (and checked against) the transcription [`OcpNlp`].
pub struct OcpStages<D: Dynamics> {
    model: D,
    rk4: Rk4,
    ws: Rk4Workspace<D::Workspace>,
    hws: Rk4HessianWorkspace<D::Workspace>,
    chain: Chain,
    kin: FrameKinematics,
    eo_jac: Matrix3xX<f64>,
    layout: Layout,
    x0: Vec<f64>,
    /// diag Q (nx), diag R (nu), ρ.
    q: Vec<f64>,
    r: Vec<f64>,
    rho: f64,
    target: ResolvedTarget,
    position: bool,
    orientation: bool,
    /// The transcription's variable bounds and start, in its layout.
    lower: Vec<f64>,
    upper: Vec<f64>,
    start: Vec<f64>,
    /// h·j̄ per joint.
    du: Vec<f64>,
    /// Per stage: (index in z_k, value) of each component fixed by equal bounds.
    fixed: Vec<Vec<(usize, f64)>>,
    /// Scratch: ∂F/∂x, ∂F/∂u, the RK4 curvature over (x, u).
    dfdx: DMatrix<f64>,
    dfdu: DMatrix<f64>,
    h_xu: DMatrix<f64>,
    /// Scratch: F(x_k, u_k) and the terminal pose curvature (n × n).
    next: Vec<f64>,
    term_h: DMatrix<f64>,
    /// Per stage k < N: the forward pass of the last
    /// [`StagewiseProblem::derivatives`] and the (x_k, u_k) it was taken at
    /// (nx + nu entries per stage; `taped[k]` says whether there is one), so
    /// that the Hessian at the same point (the solver asks for both at every
    /// iterate) runs the reverse pass only.
    tapes: Vec<Rk4Tape>,
    taped_at: Vec<f64>,
    taped: Vec<bool>,
}

impl<D: Dynamics + Clone> OcpStages<D> {
    /// The stagewise form of `nlp`, which `planner` built for `task` (its
    /// bounds, start, x_0 and cost weights are read from `nlp`; the step and
    /// terminal flags from the planner's settings).
    ///
    /// # Errors
    /// [`crate::ocp::OcpError::InvalidSettings`] for a scenario model (robust
    /// planning: several beam copies are not supported yet); the task's own
    /// errors from [`Task::resolve`].
    pub fn new(planner: &Planner, task: &Task, nlp: &OcpNlp<D>) -> crate::Result<Self> {
        let layout = nlp.layout().clone();
        let state = layout.state;
        check_supported(&layout)?;
        let s = planner.settings();
        let (n, nx, nu, big_n) = (state.n, layout.nx(), layout.nu(), layout.intervals);
        let weights = nlp.objective_weights();
        let (q, r) = (weights.q.clone(), weights.r.clone());
        let nv = nlp.num_variables();
        let (mut lower, mut upper, mut start) = (vec![0.0; nv], vec![0.0; nv], vec![0.0; nv]);
        nlp.variable_bounds(&mut lower, &mut upper);
        nlp.initial_point(&mut start);
        let (mut gl, mut gu) = (
            vec![0.0; nlp.num_constraints()],
            vec![0.0; nlp.num_constraints()],
        );
        nlp.constraint_bounds(&mut gl, &mut gu);
        let du = if big_n >= 2 {
            gu[layout.jerk_row(1)..layout.jerk_row(1) + nu].to_vec()
        } else {
            vec![f64::INFINITY; nu]
        };
        let x0 = lower[..nx].to_vec();
        let fixed = (0..=big_n)
            .map(|k| {
                let mut f = Vec::new();
                if k >= 1 {
                    for i in 0..nx {
                        let j = layout.x(k) + i;
                        if lower[j] == upper[j] {
                            f.push((i, lower[j]));
                        }
                    }
                }
                if k < big_n {
                    for i in 0..nu {
                        let j = layout.u(k) + i;
                        if lower[j] == upper[j] {
                            f.push((nx + nu + i, lower[j]));
                        }
                    }
                }
                f
            })
            .collect();
        let model = nlp.model().clone();
        let rk4 = Rk4::new(s.step, s.substeps)?;
        let hws = rk4.hessian_workspace(&model);
        Ok(Self {
            ws: rk4.workspace(&model),
            rk4,
            model,
            chain: planner.chain().clone(),
            kin: FrameKinematics::new(n),
            eo_jac: Matrix3xX::zeros(n),
            x0,
            q,
            r,
            rho: weights.rho,
            target: task.resolve(planner.chain())?,
            position: s.terminal.position,
            orientation: s.terminal.orientation,
            lower,
            upper,
            start,
            du,
            fixed,
            dfdx: DMatrix::zeros(nx, nx),
            dfdu: DMatrix::zeros(nx, nu),
            h_xu: DMatrix::zeros(nx + nu, nx + nu),
            next: vec![0.0; nx],
            term_h: DMatrix::zeros(n, n),
            tapes: (0..big_n).map(|_| hws.new_tape()).collect(),
            taped_at: vec![0.0; big_n * (nx + nu)],
            taped: vec![false; big_n],
            hws,
            layout,
        })
    }
}

/// Whether the stagewise form can carry an NLP of `layout`: one beam (OCP 11)
/// or none (the aOCP).
///
/// # Errors
/// [`crate::ocp::OcpError::InvalidSettings`] for several beam rows (a robust
/// plan's scenario copies or sensitivities), naming the fix (the Ipopt backend).
pub fn check_supported(layout: &Layout) -> Result<(), crate::ocp::OcpError> {
    let beams = layout.state.beams;
    if beams > 1 {
        return Err(crate::ocp::OcpError::InvalidSettings(format!(
            "the model has {beams} beam rows (robust planning: scenario copies or \
             sensitivities); the stagewise OCP supports one beam or none: plan with the \
             Ipopt backend"
        )));
    }
    Ok(())
}

impl<D: Dynamics> OcpStages<D> {
    /// The transcription's variables (its [`Layout`]) of a solution of this
    /// problem: x_k and u_k of each z_k (w_k = u_{k−1} dropped).
    pub fn nlp_variables(&self, solution: &super::IpmSolution) -> Vec<f64> {
        let mut x = vec![0.0; self.lower.len()];
        self.to_nlp_variables(&solution.z, &mut x);
        x
    }

    /// The multipliers of a solution of this problem in the transcription's
    /// rows and variables, with Ipopt's signs (∇f + Jᵀλ − z_L + z_U = 0):
    /// `(λ, z_L, z_U)`.
    ///
    /// - defect F(x_k, u_k) − x_{k+1}: the x part of λ_{k+1} (the part of
    ///   w_{k+1} = u_k has no row of its own: its stationarity is that of
    ///   u_k through the jerk row k + 1 and the cost ρ‖u_{k+1} − u_k‖²);
    /// - jerk row u_k − u_{k−1}: y_k (the same row, u_k − w_k);
    /// - terminal pose rows: their μ_N;
    /// - a free bound: the stage's bound multiplier;
    /// - a variable fixed by equal bounds (x_0 by x_0 = x̄_0 with multiplier
    ///   −λ_0, the others by an equality row with μ): its signed multiplier
    ///   m (∇ + m = 0) split as z_U = max(m, 0), z_L = max(−m, 0).
    pub fn nlp_multipliers(&self, solution: &super::IpmSolution) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let l = &self.layout;
        let (nx, nu, big_n) = (l.nx(), l.nu(), l.intervals);
        let nv = self.lower.len();
        let mut lambda = vec![0.0; l.num_constraints()];
        let (mut zl, mut zu) = (vec![0.0; nv], vec![0.0; nv]);
        // Position in the NLP's variables of component i of z_k (None for w_k).
        let nlp_index = |k: usize, i: usize| match i {
            i if i < nx => Some(l.x(k) + i),
            i if i >= nx + nu && k < big_n => Some(l.u(k) + i - nx - nu),
            _ => None,
        };
        let mut signed = |j: usize, m: f64| {
            zu[j] = m.max(0.0);
            zl[j] = (-m).max(0.0);
        };
        for i in 0..nx {
            signed(l.x(0) + i, -solution.lambda[0][i]);
        }
        for (k, fixed) in self.fixed.iter().enumerate() {
            for (e, &(i, _)) in fixed.iter().enumerate() {
                if let Some(j) = nlp_index(k, i) {
                    signed(j, solution.mu_eq[k][e]);
                }
            }
        }
        for k in 0..=big_n {
            for i in 0..solution.z[k].len() {
                if let Some(j) = nlp_index(k, i)
                    && self.lower[j] < self.upper[j]
                {
                    zl[j] = solution.bound_lower[k][i];
                    zu[j] = solution.bound_upper[k][i];
                }
            }
        }
        for k in 0..big_n {
            let r = l.defect_row(k);
            lambda[r..r + nx].copy_from_slice(&solution.lambda[k + 1].as_slice()[..nx]);
            if k >= 1 {
                let r = l.jerk_row(k);
                lambda[r..r + nu].copy_from_slice(solution.y[k].as_slice());
            }
        }
        let r = l.terminal_row();
        let pose = &solution.mu_eq[big_n].as_slice()[self.fixed[big_n].len()..];
        lambda[r..r + pose.len()].copy_from_slice(pose);
        (lambda, zl, zu)
    }

    /// The transcription's layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The transcription's variables (its [`Layout`]) from stagewise z_k.
    pub fn to_nlp_variables(&self, z: &[nalgebra::DVector<f64>], out: &mut [f64]) {
        let (nx, nu) = (self.layout.nx(), self.layout.nu());
        for (k, zk) in z.iter().enumerate() {
            out[self.layout.x(k)..self.layout.x(k) + nx].copy_from_slice(&zk.as_slice()[..nx]);
            if k < self.layout.intervals {
                out[self.layout.u(k)..self.layout.u(k) + nu]
                    .copy_from_slice(&zk.as_slice()[nx + nu..]);
            }
        }
    }

    fn pose_rows(&self) -> usize {
        3 * usize::from(self.position) + 3 * usize::from(self.orientation)
    }

    fn terminal_pose(&mut self, z: &[f64]) -> bool {
        let n = self.layout.state.n;
        self.chain.pose_jacobian(&z[..n], &mut self.kin).is_ok()
    }
}

impl<D: Dynamics> StagewiseProblem for OcpStages<D> {
    fn num_intervals(&self) -> usize {
        self.layout.intervals
    }

    fn dims(&self, k: usize) -> StageDims {
        let (nx, nu, big_n) = (self.layout.nx(), self.layout.nu(), self.layout.intervals);
        let terminal = k == big_n;
        StageDims {
            nx: nx + nu,
            nu: if terminal { 0 } else { nu },
            ng: if k >= 1 && !terminal { nu } else { 0 },
            ne: self.fixed[k].len() + if terminal { self.pose_rows() } else { 0 },
        }
    }

    fn initial_state(&self, x0: &mut [f64]) {
        let nx = self.layout.nx();
        x0[..nx].copy_from_slice(&self.x0);
        x0[nx..].fill(0.0);
    }

    fn initial_guess(&self, k: usize, z: &mut [f64]) {
        let (nx, nu, l) = (self.layout.nx(), self.layout.nu(), &self.layout);
        z[..nx].copy_from_slice(&self.start[l.x(k)..l.x(k) + nx]);
        if k >= 1 {
            z[nx..nx + nu].copy_from_slice(&self.start[l.u(k - 1)..l.u(k - 1) + nu]);
        } else {
            z[nx..nx + nu].fill(0.0);
        }
        if k < l.intervals {
            z[nx + nu..].copy_from_slice(&self.start[l.u(k)..l.u(k) + nu]);
        }
    }

    fn bounds(&self, k: usize, lower: &mut [f64], upper: &mut [f64]) {
        let (nx, nu, l) = (self.layout.nx(), self.layout.nu(), &self.layout);
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
        let mut copy = |at: usize, from: usize| {
            // Fixed components are equality rows, not bounds.
            if self.lower[from] < self.upper[from] {
                lower[at] = self.lower[from];
                upper[at] = self.upper[from];
            }
        };
        if k >= 1 {
            for i in 0..nx {
                copy(i, l.x(k) + i);
            }
        }
        if k < l.intervals {
            for i in 0..nu {
                copy(nx + nu + i, l.u(k) + i);
            }
        }
    }

    fn ineq_bounds(&self, _k: usize, lower: &mut [f64], upper: &mut [f64]) {
        for (j, (lo, hi)) in lower.iter_mut().zip(upper.iter_mut()).enumerate() {
            (*lo, *hi) = (-self.du[j], self.du[j]);
        }
    }

    fn evaluate(&mut self, k: usize, z: &[f64], out: StageValues<'_>) -> bool {
        let (nx, nu, big_n) = (self.layout.nx(), self.layout.nu(), self.layout.intervals);
        let mut cost = 0.0;
        for (e, &(i, v)) in self.fixed[k].iter().enumerate() {
            out.eq[e] = z[i] - v;
        }
        if k == big_n {
            *out.cost = 0.0;
            if self.pose_rows() > 0 {
                if !self.terminal_pose(z) {
                    return false;
                }
                let mut r = self.fixed[k].len();
                if self.position {
                    let e = self.kin.position - self.target.position;
                    out.eq[r..r + 3].copy_from_slice(e.as_slice());
                    r += 3;
                }
                if self.orientation {
                    let e = orientation_error(&self.kin.rotation, &self.target.rotation);
                    out.eq[r..r + 3].copy_from_slice(e.as_slice());
                }
            }
            return true;
        }
        let (x, w, u) = (&z[..nx], &z[nx..nx + nu], &z[nx + nu..]);
        for i in 0..nx {
            let d = x[i] - self.x0[i];
            cost += self.q[i] * d * d;
        }
        for j in 0..nu {
            cost += self.r[j] * u[j] * u[j];
            if k >= 1 {
                let d = u[j] - w[j];
                cost += self.rho * d * d;
                out.ineq[j] = d;
            }
        }
        *out.cost = cost;
        self.rk4
            .step(&self.model, &mut self.ws, x, u, &mut out.next[..nx]);
        out.next[nx..].copy_from_slice(u);
        true
    }

    fn derivatives(&mut self, k: usize, z: &[f64], out: StageDerivatives<'_>) -> bool {
        let (nx, nu, big_n) = (self.layout.nx(), self.layout.nu(), self.layout.intervals);
        // Slice fills: a matrix's own `fill` goes entry by entry.
        out.grad.fill(0.0);
        out.eq.as_mut_slice().fill(0.0);
        for (e, &(i, _)) in self.fixed[k].iter().enumerate() {
            out.eq[(e, i)] = 1.0;
        }
        if k == big_n {
            if self.pose_rows() > 0 {
                if !self.terminal_pose(z) {
                    return false;
                }
                let (n, mut r) = (self.layout.state.n, self.fixed[k].len());
                if self.position {
                    for t in 0..3 {
                        for j in 0..n {
                            out.eq[(r + t, j)] = self.kin.jacobian[(t, j)];
                        }
                    }
                    r += 3;
                }
                if self.orientation {
                    let jw = self.kin.jacobian.fixed_rows::<3>(3);
                    orientation_error_jacobian(
                        &self.kin.rotation,
                        &self.target.rotation,
                        &jw,
                        &mut self.eo_jac,
                    );
                    for t in 0..3 {
                        for j in 0..n {
                            out.eq[(r + t, j)] = self.eo_jac[(t, j)];
                        }
                    }
                }
            }
            return true;
        }
        let (x, w, u) = (&z[..nx], &z[nx..nx + nu], &z[nx + nu..]);
        for i in 0..nx {
            out.grad[i] = 2.0 * self.q[i] * (x[i] - self.x0[i]);
        }
        out.ineq.as_mut_slice().fill(0.0);
        for j in 0..nu {
            out.grad[nx + nu + j] = 2.0 * self.r[j] * u[j];
            if k >= 1 {
                let d = 2.0 * self.rho * (u[j] - w[j]);
                out.grad[nx + nu + j] += d;
                out.grad[nx + j] = -d;
                out.ineq[(j, nx + j)] = -1.0;
                out.ineq[(j, nx + nu + j)] = 1.0;
            }
        }
        let a = &mut *out.dynamics;
        a.as_mut_slice().fill(0.0);
        // x_{k+1} rows: [∂F/∂x 0 ∂F/∂u]; w_{k+1} rows: [0 0 I].
        if self.hws.has_curvature() {
            self.rk4.step_with_sensitivities_taped(
                &self.model,
                &mut self.ws,
                x,
                u,
                &mut self.next,
                &mut self.dfdx,
                &mut self.dfdu,
                &mut self.tapes[k],
            );
            let at = &mut self.taped_at[k * (nx + nu)..(k + 1) * (nx + nu)];
            at[..nx].copy_from_slice(x);
            at[nx..].copy_from_slice(u);
            self.taped[k] = true;
        } else {
            self.rk4.step_with_sensitivities(
                &self.model,
                &mut self.ws,
                x,
                u,
                &mut self.next,
                &mut self.dfdx,
                &mut self.dfdu,
            );
        }
        // Column by column (all column-major): ∂F/∂x into columns 0..nx,
        // ∂F/∂u into nx + nu.., rows 0..nx.
        let rows = a.nrows();
        let (dst, fx, fu) = (a.as_mut_slice(), self.dfdx.as_slice(), self.dfdu.as_slice());
        for (c, col) in fx.chunks_exact(nx).enumerate() {
            dst[c * rows..c * rows + nx].copy_from_slice(col);
        }
        for (c, col) in fu.chunks_exact(nx).enumerate() {
            let at = (nx + nu + c) * rows;
            dst[at..at + nx].copy_from_slice(col);
        }
        for j in 0..nu {
            a[(nx + j, nx + nu + j)] = 1.0;
        }
        true
    }

    fn hessian(
        &mut self,
        k: usize,
        z: &[f64],
        m: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool {
        let (nx, nu, big_n) = (self.layout.nx(), self.layout.nu(), self.layout.intervals);
        // Slice fills: a matrix's own `fill` goes entry by entry.
        hess.as_mut_slice().fill(0.0);
        let sigma = m.objective;
        if k == big_n {
            if self.pose_rows() > 0 {
                if !self.terminal_pose(z) {
                    return false;
                }
                let r0 = self.fixed[k].len();
                let mut r = r0;
                let lp = if self.position {
                    r += 3;
                    Vector3::new(m.eq[r0], m.eq[r0 + 1], m.eq[r0 + 2])
                } else {
                    Vector3::zeros()
                };
                let lo = if self.orientation {
                    Vector3::new(m.eq[r], m.eq[r + 1], m.eq[r + 2])
                } else {
                    Vector3::zeros()
                };
                let n = self.layout.state.n;
                terminal_hessian(&self.kin, &self.target.rotation, &lp, &lo, &mut self.term_h);
                hess.view_mut((0, 0), (n, n)).copy_from(&self.term_h);
            }
            return true;
        }
        let (x, u) = (&z[..nx], &z[nx + nu..]);
        self.h_xu.as_mut_slice().fill(0.0);
        let at = &self.taped_at[k * (nx + nu)..(k + 1) * (nx + nu)];
        let taped = self.taped[k] && at[..nx] == *x && at[nx..] == *u;
        let lambda = &m.dynamics[..nx];
        let ok = if taped {
            let tape = &self.tapes[k];
            self.rk4
                .tape_hessian(&self.model, &mut self.hws, tape, lambda, &mut self.h_xu)
        } else {
            self.rk4
                .step_hessian(&self.model, &mut self.hws, x, u, lambda, &mut self.h_xu)
        };
        if !ok {
            return false;
        }
        // (x, u) → (x, w, u): u moves from column nx to nx + nu (and so do
        // its rows); the w rows and columns stay zero.
        let (nz, rows) = (nx + nu, hess.nrows());
        let dst = hess.as_mut_slice();
        for (j, src) in self.h_xu.as_slice().chunks_exact(nz).enumerate() {
            let c = if j < nx { j } else { j + nu };
            let col = &mut dst[c * rows..(c + 1) * rows];
            col[..nx].copy_from_slice(&src[..nx]);
            col[nz..nz + nu].copy_from_slice(&src[nx..]);
        }
        for i in 0..nx {
            hess[(i, i)] += 2.0 * sigma * self.q[i];
        }
        for j in 0..nu {
            let (wj, uj) = (nx + j, nx + nu + j);
            hess[(uj, uj)] += 2.0 * sigma * self.r[j];
            if k >= 1 {
                let c = 2.0 * sigma * self.rho;
                hess[(uj, uj)] += c;
                hess[(wj, wj)] += c;
                hess[(uj, wj)] -= c;
                hess[(wj, uj)] -= c;
            }
        }
        true
    }
}
