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
//!
//! # Stages in parallel
//! Each stage's values, derivatives and Hessian depend on z_k (and its
//! multipliers) only, so the batch methods
//! ([`StagewiseProblem::evaluate_all`] and the others) split the stages into
//! contiguous chunks, each with its own scratch (built once, with the
//! problem), and, on a worker of rayon's pool (feature `parallel`; the
//! planner runs its solves there, [`crate::ocp::OcpSettings::parallel_stages`]),
//! split them with `rayon::join`: an idle worker takes over chunks, a busy
//! pool (a parallel sweep) leaves them to the solve's own worker. Off the
//! pool (`rayon::join` would park the caller and wake the pool at every
//! batch) the chunks go one after another on the calling thread. The
//! per-stage forward-pass tapes belong to their stages, not to a chunk, and
//! no stage reads another's scratch before overwriting it, so every stage's
//! outputs are those of the per-stage methods bit for bit, whatever the
//! split.

// Index loops mirror the maths (stage blocks of several arrays at once).
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, Matrix3xX, Vector3};

use super::StagewiseProblem;
use super::problem::{
    DerivativesBatch, HessianBatch, StageBatch, StageDerivatives, StageDims, StageHessian,
    StageMultipliers, StageValues, ValuesBatch, each_stage,
};
use crate::integrator::{Rk4, Rk4HessianWorkspace, Rk4Tape, Rk4Workspace};
use crate::kinematics::{Chain, FrameKinematics, orientation_error, orientation_error_jacobian};
use crate::model::Dynamics;
use crate::ocp::{Layout, OcpNlp, Planner, ResolvedTarget, Task, terminal_hessian};
use crate::solver::Nlp;

/// The OCP of a [`Planner`] and [`Task`] as a [`StagewiseProblem`], built
/// next to (and checked against) the transcription [`OcpNlp`].
pub struct OcpStages<D: Dynamics> {
    terms: Terms<D>,
    /// One scratch per chunk of a batch call (see the module docs).
    scratch: Vec<Scratch<D::Workspace>>,
    /// Per stage k < N: the last taped forward pass (of a derivative pass,
    /// or of a value pass at a trial point) with its sensitivities, so that
    /// the derivatives and the Hessian at the same point run only what is
    /// left (see [`StageTape`]).
    tapes: Vec<StageTape>,
}

/// What every stage reads and none writes: the model, the transcription's
/// data and the weights.
struct Terms<D: Dynamics> {
    model: D,
    rk4: Rk4,
    chain: Chain,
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
    /// The model declares curvature: the derivatives tape their forward pass.
    curved: bool,
}

/// Scratch of one stage evaluation at a time: every entry is written before
/// it is read, so what a stage returns does not depend on which stages used
/// the scratch before it.
struct Scratch<W> {
    ws: Rk4Workspace<W>,
    hws: Rk4HessianWorkspace<W>,
    kin: FrameKinematics,
    eo_jac: Matrix3xX<f64>,
    /// ∂F/∂x, ∂F/∂u of a model without curvature (a curved model's go to
    /// its stage's [`StageTape`]), the RK4 curvature over (x, u).
    dfdx: DMatrix<f64>,
    dfdu: DMatrix<f64>,
    h_xu: DMatrix<f64>,
    /// F(x_k, u_k) and the terminal pose curvature (n × n).
    next: Vec<f64>,
    term_h: DMatrix<f64>,
}

/// Stage k's taped forward pass and the (x_k, u_k) it was taken at (`valid`
/// says whether there is one), with the step's sensitivities there.
///
/// A value pass at a trial point takes the sensitivities and the tape
/// along (`pending`): when the trial point is accepted, as the first one
/// mostly is, the derivative pass there reuses them instead of stepping
/// again. A trial point that is not accepted (a second value pass comes
/// before any derivative pass) makes the stage `cooling`: plain value
/// passes until the next derivative pass, so that a backtracking line
/// search wastes one such step per iteration at most. Bit for bit the same
/// values either way (both steps run the same arithmetic).
struct StageTape {
    tape: Rk4Tape,
    at: Vec<f64>,
    valid: bool,
    /// ∂F/∂x and ∂F/∂u at `at`.
    dfdx: DMatrix<f64>,
    dfdu: DMatrix<f64>,
    /// Taken by a value pass and not yet used by a derivative pass.
    pending: bool,
    cooling: bool,
}

impl StageTape {
    /// Whether the next value pass should take the sensitivities along.
    fn speculate(&mut self) -> bool {
        if self.pending {
            // The last trial point was not accepted.
            self.pending = false;
            self.cooling = true;
        }
        !self.cooling
    }

    /// Whether the tape and sensitivities were taken at (x, u).
    fn taken_at(&self, x: &[f64], u: &[f64]) -> bool {
        let nx = x.len();
        self.valid && self.at[..nx] == *x && self.at[nx..] == *u
    }
}

/// Chunks per thread of rayon's pool in a batch call: more than one, so
/// that a thread that finishes early (or a busy core) can be balanced by
/// work stealing.
#[cfg(feature = "parallel")]
const CHUNKS_PER_THREAD: usize = 2;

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
        let scratch = |_| Scratch {
            ws: rk4.workspace(&model),
            hws: rk4.hessian_workspace(&model),
            kin: FrameKinematics::new(n),
            eo_jac: Matrix3xX::zeros(n),
            dfdx: DMatrix::zeros(nx, nx),
            dfdu: DMatrix::zeros(nx, nu),
            h_xu: DMatrix::zeros(nx + nu, nx + nu),
            next: vec![0.0; nx],
            term_h: DMatrix::zeros(n, n),
        };
        #[cfg(feature = "parallel")]
        let chunks = (CHUNKS_PER_THREAD * rayon::current_num_threads()).clamp(1, big_n + 1);
        #[cfg(not(feature = "parallel"))]
        let chunks = 1;
        let scratch: Vec<_> = (0..chunks).map(scratch).collect();
        let hws = &scratch[0].hws;
        let tapes = (0..big_n)
            .map(|_| StageTape {
                tape: hws.new_tape(),
                at: vec![0.0; nx + nu],
                valid: false,
                dfdx: DMatrix::zeros(nx, nx),
                dfdu: DMatrix::zeros(nx, nu),
                pending: false,
                cooling: false,
            })
            .collect();
        let terms = Terms {
            curved: hws.has_curvature(),
            rk4,
            model,
            chain: planner.chain().clone(),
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
            layout,
        };
        Ok(Self {
            terms,
            scratch,
            tapes,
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
    /// problem: x_k and u_k of each z_k (w_k = u_{k−1} dropped), projected
    /// into the transcription's bounds as Ipopt's `honor_original_bounds`
    /// does (with [`super::IpmOptions::bound_relax_factor`] the solution may
    /// pass them by that factor × max(1, |bound|)).
    pub fn nlp_variables(&self, solution: &super::IpmSolution) -> Vec<f64> {
        let mut x = vec![0.0; self.terms.lower.len()];
        self.to_nlp_variables(&solution.z, &mut x);
        for ((xi, &lo), &hi) in x.iter_mut().zip(&self.terms.lower).zip(&self.terms.upper) {
            // (A NaN stays as it is.)
            if *xi < lo {
                *xi = lo;
            } else if *xi > hi {
                *xi = hi;
            }
        }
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
        let l = &self.terms.layout;
        let (nx, nu, big_n) = (l.nx(), l.nu(), l.intervals);
        let nv = self.terms.lower.len();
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
        for (k, fixed) in self.terms.fixed.iter().enumerate() {
            for (e, &(i, _)) in fixed.iter().enumerate() {
                if let Some(j) = nlp_index(k, i) {
                    signed(j, solution.mu_eq[k][e]);
                }
            }
        }
        for k in 0..=big_n {
            for i in 0..solution.z[k].len() {
                if let Some(j) = nlp_index(k, i)
                    && self.terms.lower[j] < self.terms.upper[j]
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
        let pose = &solution.mu_eq[big_n].as_slice()[self.terms.fixed[big_n].len()..];
        lambda[r..r + pose.len()].copy_from_slice(pose);
        (lambda, zl, zu)
    }

    /// The transcription's layout.
    pub fn layout(&self) -> &Layout {
        &self.terms.layout
    }

    /// The transcription's variables (its [`Layout`]) from stagewise z_k.
    pub fn to_nlp_variables(&self, z: &[nalgebra::DVector<f64>], out: &mut [f64]) {
        let (nx, nu) = (self.terms.layout.nx(), self.terms.layout.nu());
        for (k, zk) in z.iter().enumerate() {
            out[self.terms.layout.x(k)..self.terms.layout.x(k) + nx]
                .copy_from_slice(&zk.as_slice()[..nx]);
            if k < self.terms.layout.intervals {
                out[self.terms.layout.u(k)..self.terms.layout.u(k) + nu]
                    .copy_from_slice(&zk.as_slice()[nx + nu..]);
            }
        }
    }
}

impl<D: Dynamics> Terms<D> {
    fn pose_rows(&self) -> usize {
        3 * usize::from(self.position) + 3 * usize::from(self.orientation)
    }

    fn terminal_pose(&self, kin: &mut FrameKinematics, z: &[f64]) -> bool {
        let n = self.layout.state.n;
        self.chain.pose_jacobian(&z[..n], kin).is_ok()
    }

    /// The RK4 step from (x, u) into `next`, its sensitivities and tape into
    /// `t`, which then holds them at (x, u).
    fn taped_step(
        &self,
        ws: &mut Rk4Workspace<D::Workspace>,
        t: &mut StageTape,
        x: &[f64],
        u: &[f64],
        next: &mut [f64],
    ) {
        self.rk4.step_with_sensitivities_taped(
            &self.model,
            ws,
            x,
            u,
            next,
            &mut t.dfdx,
            &mut t.dfdu,
            &mut t.tape,
        );
        t.at[..x.len()].copy_from_slice(x);
        t.at[x.len()..].copy_from_slice(u);
        t.valid = true;
    }

    /// [`StagewiseProblem::evaluate`] of stage k with scratch `sc`, taking
    /// the step's sensitivities into `tape` (stage k's) where
    /// [`StageTape::speculate`] says so.
    fn evaluate(
        &self,
        sc: &mut Scratch<D::Workspace>,
        tape: Option<&mut StageTape>,
        k: usize,
        z: &[f64],
        out: StageValues<'_>,
    ) -> bool {
        let (nx, nu, big_n) = (self.layout.nx(), self.layout.nu(), self.layout.intervals);
        let mut cost = 0.0;
        for (e, &(i, v)) in self.fixed[k].iter().enumerate() {
            out.eq[e] = z[i] - v;
        }
        if k == big_n {
            *out.cost = 0.0;
            if self.pose_rows() > 0 {
                if !self.terminal_pose(&mut sc.kin, z) {
                    return false;
                }
                let mut r = self.fixed[k].len();
                if self.position {
                    let e = sc.kin.position - self.target.position;
                    out.eq[r..r + 3].copy_from_slice(e.as_slice());
                    r += 3;
                }
                if self.orientation {
                    let e = orientation_error(&sc.kin.rotation, &self.target.rotation);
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
        let speculated = match tape {
            Some(t) if self.curved => t.speculate().then_some(t),
            _ => None,
        };
        match speculated {
            Some(t) => {
                self.taped_step(&mut sc.ws, t, x, u, &mut out.next[..nx]);
                t.pending = true;
            }
            _ => self
                .rk4
                .step(&self.model, &mut sc.ws, x, u, &mut out.next[..nx]),
        }
        out.next[nx..].copy_from_slice(u);
        true
    }

    /// [`StagewiseProblem::derivatives`] of stage k with scratch `sc`,
    /// taping the forward pass into `tape` (stage k's; `None` at k = N).
    fn derivatives(
        &self,
        sc: &mut Scratch<D::Workspace>,
        tape: Option<&mut StageTape>,
        k: usize,
        z: &[f64],
        out: StageDerivatives<'_>,
    ) -> bool {
        let (nx, nu, big_n) = (self.layout.nx(), self.layout.nu(), self.layout.intervals);
        // Slice fills: a matrix's own `fill` goes entry by entry.
        out.grad.fill(0.0);
        out.eq.as_mut_slice().fill(0.0);
        for (e, &(i, _)) in self.fixed[k].iter().enumerate() {
            out.eq[(e, i)] = 1.0;
        }
        if k == big_n {
            if self.pose_rows() > 0 {
                if !self.terminal_pose(&mut sc.kin, z) {
                    return false;
                }
                let (n, mut r) = (self.layout.state.n, self.fixed[k].len());
                if self.position {
                    for t in 0..3 {
                        for j in 0..n {
                            out.eq[(r + t, j)] = sc.kin.jacobian[(t, j)];
                        }
                    }
                    r += 3;
                }
                if self.orientation {
                    let jw = sc.kin.jacobian.fixed_rows::<3>(3);
                    orientation_error_jacobian(
                        &sc.kin.rotation,
                        &self.target.rotation,
                        &jw,
                        &mut sc.eo_jac,
                    );
                    for t in 0..3 {
                        for j in 0..n {
                            out.eq[(r + t, j)] = sc.eo_jac[(t, j)];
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
        // x_{k+1} rows: [∂F/∂x 0 ∂F/∂u]; w_{k+1} rows: [0 0 I].
        let (fx, fu) = if let (true, Some(t)) = (self.curved, tape) {
            // Taken at this point already (by its value pass): reuse.
            if !t.taken_at(x, u) {
                self.taped_step(&mut sc.ws, t, x, u, &mut sc.next);
            }
            (t.pending, t.cooling) = (false, false);
            (t.dfdx.as_slice(), t.dfdu.as_slice())
        } else {
            self.rk4.step_with_sensitivities(
                &self.model,
                &mut sc.ws,
                x,
                u,
                &mut sc.next,
                &mut sc.dfdx,
                &mut sc.dfdu,
            );
            (sc.dfdx.as_slice(), sc.dfdu.as_slice())
        };
        // Column by column (all column-major): ∂F/∂x into columns 0..nx,
        // ∂F/∂u into nx + nu.., rows 0..nx; every other entry 0 but the
        // identity of the w_{k+1} rows (each entry written once).
        let rows = a.nrows();
        let dst = a.as_mut_slice();
        for (c, col) in fx.chunks_exact(nx).enumerate() {
            dst[c * rows..c * rows + nx].copy_from_slice(col);
            dst[c * rows + nx..(c + 1) * rows].fill(0.0);
        }
        dst[nx * rows..(nx + nu) * rows].fill(0.0);
        for (c, col) in fu.chunks_exact(nx).enumerate() {
            let at = (nx + nu + c) * rows;
            dst[at..at + nx].copy_from_slice(col);
            dst[at + nx..at + rows].fill(0.0);
        }
        for j in 0..nu {
            a[(nx + j, nx + nu + j)] = 1.0;
        }
        true
    }

    /// [`StagewiseProblem::hessian`] of stage k with scratch `sc`, from
    /// `tape` (stage k's) when it was taken at z_k.
    fn hessian(
        &self,
        sc: &mut Scratch<D::Workspace>,
        tape: Option<&StageTape>,
        k: usize,
        z: &[f64],
        m: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool {
        let (nx, nu, big_n) = (self.layout.nx(), self.layout.nu(), self.layout.intervals);
        let sigma = m.objective;
        if k == big_n {
            // Slice fills: a matrix's own `fill` goes entry by entry.
            hess.as_mut_slice().fill(0.0);
            if self.pose_rows() > 0 {
                if !self.terminal_pose(&mut sc.kin, z) {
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
                terminal_hessian(&sc.kin, &self.target.rotation, &lp, &lo, &mut sc.term_h);
                hess.view_mut((0, 0), (n, n)).copy_from(&sc.term_h);
            }
            return true;
        }
        let (x, u) = (&z[..nx], &z[nx + nu..]);
        // Both Hessian calls write h_xu out whole.
        let taped = tape.filter(|t| t.taken_at(x, u));
        let lambda = &m.dynamics[..nx];
        let ok = if let Some(t) = taped {
            self.rk4
                .tape_hessian(&self.model, &mut sc.hws, &t.tape, lambda, &mut sc.h_xu)
        } else {
            self.rk4
                .step_hessian(&self.model, &mut sc.hws, x, u, lambda, &mut sc.h_xu)
        };
        if !ok {
            return false;
        }
        // (x, u) → (x, w, u): u moves from column nx to nx + nu (and so do
        // its rows); the w rows and columns are zero (written here, so that
        // every entry is written once).
        let (nz, rows) = (nx + nu, hess.nrows());
        let dst = hess.as_mut_slice();
        dst[nx * rows..nz * rows].fill(0.0);
        for (j, src) in sc.h_xu.as_slice().chunks_exact(nz).enumerate() {
            let c = if j < nx { j } else { j + nu };
            let col = &mut dst[c * rows..(c + 1) * rows];
            col[..nx].copy_from_slice(&src[..nx]);
            col[nx..nz].fill(0.0);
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

impl<D: Dynamics> StagewiseProblem for OcpStages<D> {
    fn num_intervals(&self) -> usize {
        self.terms.layout.intervals
    }

    fn dims(&self, k: usize) -> StageDims {
        let (nx, nu, big_n) = (
            self.terms.layout.nx(),
            self.terms.layout.nu(),
            self.terms.layout.intervals,
        );
        let terminal = k == big_n;
        StageDims {
            nx: nx + nu,
            nu: if terminal { 0 } else { nu },
            ng: if k >= 1 && !terminal { nu } else { 0 },
            ne: self.terms.fixed[k].len() + if terminal { self.terms.pose_rows() } else { 0 },
        }
    }

    fn initial_state(&self, x0: &mut [f64]) {
        let nx = self.terms.layout.nx();
        x0[..nx].copy_from_slice(&self.terms.x0);
        x0[nx..].fill(0.0);
    }

    fn initial_guess(&self, k: usize, z: &mut [f64]) {
        let (nx, nu, l) = (
            self.terms.layout.nx(),
            self.terms.layout.nu(),
            &self.terms.layout,
        );
        z[..nx].copy_from_slice(&self.terms.start[l.x(k)..l.x(k) + nx]);
        if k >= 1 {
            z[nx..nx + nu].copy_from_slice(&self.terms.start[l.u(k - 1)..l.u(k - 1) + nu]);
        } else {
            z[nx..nx + nu].fill(0.0);
        }
        if k < l.intervals {
            z[nx + nu..].copy_from_slice(&self.terms.start[l.u(k)..l.u(k) + nu]);
        }
    }

    fn bounds(&self, k: usize, lower: &mut [f64], upper: &mut [f64]) {
        let (nx, nu, l) = (
            self.terms.layout.nx(),
            self.terms.layout.nu(),
            &self.terms.layout,
        );
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
        let mut copy = |at: usize, from: usize| {
            // Fixed components are equality rows, not bounds.
            if self.terms.lower[from] < self.terms.upper[from] {
                lower[at] = self.terms.lower[from];
                upper[at] = self.terms.upper[from];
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
            (*lo, *hi) = (-self.terms.du[j], self.terms.du[j]);
        }
    }

    fn evaluate(&mut self, k: usize, z: &[f64], out: StageValues<'_>) -> bool {
        let tape = self.tapes.get_mut(k);
        self.terms.evaluate(&mut self.scratch[0], tape, k, z, out)
    }

    fn derivatives(&mut self, k: usize, z: &[f64], out: StageDerivatives<'_>) -> bool {
        let tape = self.tapes.get_mut(k);
        self.terms
            .derivatives(&mut self.scratch[0], tape, k, z, out)
    }

    fn hessian(
        &mut self,
        k: usize,
        z: &[f64],
        m: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool {
        let tape = self.tapes.get(k);
        self.terms
            .hessian(&mut self.scratch[0], tape, k, z, m, hess)
    }

    fn evaluate_all(&mut self, batch: impl ValuesBatch) -> bool {
        self.chunked(batch, &|terms, sc, tape, k, b, i| {
            let (z, out) = b.values(i);
            terms.evaluate(sc, tape, k, z, out)
        })
    }

    fn derivatives_all(&mut self, batch: impl DerivativesBatch) -> bool {
        self.chunked(batch, &|terms, sc, tape, k, b, i| {
            let (z, out) = b.derivatives(i);
            terms.derivatives(sc, tape, k, z, out)
        })
    }

    fn hessian_all(&mut self, batch: impl HessianBatch) -> bool {
        self.chunked(batch, &|terms, sc, tape, k, b, i| {
            let (z, m, hess) = b.hessian(i);
            terms.hessian(sc, tape.map(|t| &*t), k, z, m, hess)
        })
    }

    /// The first two scratches, each with the shared terms and tapes (none
    /// with fewer than two: without feature `parallel`).
    fn hessian_workers(&mut self) -> Option<[impl StageHessian + Send + '_; 2]> {
        let (terms, tapes) = (&self.terms, &self.tapes[..]);
        let [a, b, ..] = &mut self.scratch[..] else {
            return None;
        };
        Some([a, b].map(|scratch| HessianWorker {
            terms,
            scratch,
            tapes,
        }))
    }
}

/// One of [`OcpStages`]' two Hessian evaluators: the shared terms and tapes
/// (which a Hessian only reads) with a scratch of its own.
struct HessianWorker<'a, D: Dynamics> {
    terms: &'a Terms<D>,
    scratch: &'a mut Scratch<D::Workspace>,
    tapes: &'a [StageTape],
}

impl<D: Dynamics> StageHessian for HessianWorker<'_, D> {
    fn hessian(
        &mut self,
        k: usize,
        z: &[f64],
        m: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool {
        self.terms
            .hessian(self.scratch, self.tapes.get(k), k, z, m, hess)
    }
}

/// One stage of a batch call: the shared terms, the chunk's scratch, the
/// stage's tape (`None` at k = N), k, the batch and the entry i of stage k.
type StageCall<D, B> = dyn Fn(
        &Terms<D>,
        &mut Scratch<<D as Dynamics>::Workspace>,
        Option<&mut StageTape>,
        usize,
        &mut B,
        usize,
    ) -> bool
    + Sync;

impl<D: Dynamics> OcpStages<D> {
    /// `call` on every stage of `batch`, in chunks (one per scratch).
    fn chunked<B: StageBatch>(&mut self, batch: B, call: &StageCall<D, B>) -> bool {
        let first = batch.first().min(self.tapes.len());
        // Off rayon's pool, one chunk (see the module docs).
        #[cfg(feature = "parallel")]
        let parts = if rayon::current_thread_index().is_some() {
            self.scratch.len()
        } else {
            1
        };
        #[cfg(not(feature = "parallel"))]
        let parts = 1;
        let scratch = &mut self.scratch[..parts];
        chunks(&self.terms, scratch, &mut self.tapes[first..], batch, call)
    }
}

/// `call` on every stage of `batch` with `tapes` (entry i's tape is
/// `tapes[i]`, if any): split in two, the halves on rayon's pool, until one
/// scratch is left for a chunk, which goes stage by stage up to its first
/// failure.
fn chunks<D: Dynamics, B: StageBatch>(
    terms: &Terms<D>,
    scratch: &mut [Scratch<D::Workspace>],
    tapes: &mut [StageTape],
    batch: B,
    call: &StageCall<D, B>,
) -> bool {
    #[cfg(feature = "parallel")]
    if scratch.len() >= 2 && batch.len() >= 2 {
        let half = scratch.len() / 2;
        let at = (batch.len() * half / scratch.len()).max(1);
        let (sa, sb) = scratch.split_at_mut(half);
        let (ta, tb) = tapes.split_at_mut(at.min(tapes.len()));
        let (ba, bb) = batch.split_at(at);
        let (a, b) = rayon::join(
            || chunks(terms, sa, ta, ba, call),
            || chunks(terms, sb, tb, bb, call),
        );
        return a && b;
    }
    let Some(sc) = scratch.first_mut() else {
        return false;
    };
    let mut tapes = tapes.iter_mut();
    each_stage(batch, |b, k, i| call(terms, sc, tapes.next(), k, b, i))
}
