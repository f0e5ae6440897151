//! The discretised OCP as a sparse NLP ([`crate::solver::Nlp`]): multiple
//! shooting with RK4, analytic sparse Jacobian, dynamics evaluated once per point.
//!
//! Each sparse block (defect, jerk and terminal rows of the Jacobian; stage,
//! input-increment and terminal blocks of the Hessian) is emitted by one routine
//! into a [`Sink`] that either records (row, column), counts, or writes the
//! value, so the structure, the number of non-zeros and the values cannot
//! disagree. The stage blocks of the Jacobian have the structural pattern of the
//! RK4 step ([`Rk4::step_pattern`]) derived from the model's declared
//! [`Dynamics::jacobian_pattern`].

// Index loops mirror the maths (stages, rows, columns of several arrays at once).
#![allow(clippy::needless_range_loop)]

use super::hessian::terminal_hessian;
use super::layout::Layout;
use super::settings::Bounds;
use super::task::ResolvedTarget;
use crate::integrator::{Rk4, Rk4HessianWorkspace, Rk4Tape, Rk4Workspace};
use crate::kinematics::{Chain, FrameKinematics, orientation_error, orientation_error_jacobian};
use crate::model::Dynamics;
use crate::solver::Nlp;
use nalgebra::{DMatrix, Matrix3xX};

/// Quadratic objective data of (11a): Q (diagonal, nx), R (diagonal, nu), ρ.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// diag(Q).
    pub q: Vec<f64>,
    /// diag(R).
    pub r: Vec<f64>,
    /// ρ.
    pub rho: f64,
}

/// Terminal data: pose of {b} and, for beam models, θ*(R_{b,t_f}).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terminal {
    /// Pose target.
    pub target: ResolvedTarget,
    /// Impose the position.
    pub position: bool,
    /// Impose the orientation.
    pub orientation: bool,
    /// Impose q̇_N = 0.
    pub rest: bool,
    /// θ_N (with θ̇_N = 0) for beam models, if imposed.
    pub theta: Option<f64>,
}

/// How one beam copy of a scenario model ends at t_f (robust planning,
/// [`super::RobustMethod::Scenarios`]): its indices in x, its rest angle
/// θ*_j(R_f) and frequency ω_{n,j}, and whether its rest is imposed or its
/// oscillation energy penalised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CopyTerminal {
    /// Index of θ_j in x.
    pub theta: usize,
    /// Index of θ̇_j in x.
    pub dtheta: usize,
    /// θ*_j(R_f), rad.
    pub rest_angle: f64,
    /// ω_{n,j}, rad/s.
    pub omega: f64,
    /// `None`: θ_{j,N} = θ*_j, θ̇_{j,N} = 0 as bounds (unless `epigraph`);
    /// `Some(w)`: w·(ω_{n,j}²(θ_{j,N} − θ*_j)² + θ̇_{j,N}²) added to the objective.
    pub penalty: Option<f64>,
    /// `Some(w)`: the row w·(ω_{n,j}²(θ_{j,N} − θ*_j)² + θ̇_{j,N}²) − τ ≤ 0
    /// of the minimax epigraph τ ([`super::ScenarioTerminal::Minimax`]);
    /// exclusive with `penalty`.
    pub epigraph: Option<f64>,
}

impl CopyTerminal {
    /// w·(ω²(θ_N − θ*)² + θ̇_N²) at the terminal state `xn`.
    fn energy(&self, w: f64, xn: &[f64]) -> f64 {
        let d = xn[self.theta] - self.rest_angle;
        let v = xn[self.dtheta];
        w * (self.omega * self.omega * d * d + v * v)
    }
    /// Its gradient (∂/∂θ_N, ∂/∂θ̇_N).
    fn energy_gradient(&self, w: f64, xn: &[f64]) -> (f64, f64) {
        (
            2.0 * w * self.omega * self.omega * (xn[self.theta] - self.rest_angle),
            2.0 * w * xn[self.dtheta],
        )
    }
    /// Its (constant, diagonal) Hessian (∂²/∂θ_N², ∂²/∂θ̇_N²).
    fn energy_curvature(&self, w: f64) -> (f64, f64) {
        (2.0 * w * self.omega * self.omega, 2.0 * w)
    }
}

/// The OCP's NLP for a model `D` (the beam setup or the rigid arm).
pub struct OcpNlp<D: Dynamics> {
    model: D,
    rk4: Rk4,
    ws: Rk4Workspace<D::Workspace>,
    chain: Chain,
    kin: FrameKinematics,
    eo_jac: Matrix3xX<f64>,
    layout: Layout,
    x0: Vec<f64>,
    objective: Objective,
    terminal: Terminal,
    var_lower: Vec<f64>,
    var_upper: Vec<f64>,
    con_lower: Vec<f64>,
    con_upper: Vec<f64>,
    start: Vec<f64>,
    /// Non-zeros (row, column) of a stage's [∂F/∂x | ∂F/∂u].
    stage_pattern: Vec<(usize, usize)>,
    // Per-point cache: F(x_k, u_k) and its sensitivities for every stage.
    cache_x: Vec<f64>,
    have_values: bool,
    have_sensitivities: bool,
    next: Vec<f64>,
    dfdx: Vec<DMatrix<f64>>,
    dfdu: Vec<DMatrix<f64>>,
    // Exact Hessian (if the model has second derivatives).
    exact_hessian: bool,
    hess_ws: Rk4HessianWorkspace<D::Workspace>,
    /// The forward passes of the cached point, recorded by the sensitivities
    /// for the Hessian at the same point (exact Hessian of a curved model).
    tapes: Vec<Rk4Tape>,
    /// ∇²_z of the Lagrangian's terms of each stage (nz × nz, full symmetric).
    stage_h: Vec<DMatrix<f64>>,
    terminal_h: DMatrix<f64>,
    /// Beam copies' terminal conditions (scenario models only).
    copies: Vec<CopyTerminal>,
    /// The penalties' constant Hessian on x_N: (index in x, ∂²/∂x_i² without σ).
    penalty_h: Vec<(usize, f64)>,
    /// The objective's constant Hessian (without σ), one value per Hessian
    /// entry in [`OcpNlp::hessian_entries`]' order: computed once, copied.
    objective_h: Vec<f64>,
    /// Minimax epigraph ([`CopyTerminal::epigraph`]): the copies with a row,
    /// in row order, after the layout's variables and rows (τ is the last
    /// variable, its rows the last constraints); empty without it.
    epigraph: Vec<CopyTerminal>,
    /// The epigraph rows' multipliers at the last Hessian evaluation.
    epigraph_lambda: Vec<f64>,
}

/// Which part of ∇²L [`OcpNlp::hessian_entries`] emits: the constraints'
/// curvature at the current point or the objective's constant Hessian.
#[derive(Clone, Copy)]
enum HessianPart {
    Constraints,
    Objective,
}

/// Where a block emitter puts each sparse entry (row, column, value): the value
/// is only computed by sinks that want it.
trait Sink {
    fn put(&mut self, row: usize, col: usize, value: impl FnOnce() -> f64);

    /// Entries (row, col0 + i) = values[i], in that order; a [`Values`] sink
    /// copies the run at once.
    #[inline(always)]
    fn put_run(&mut self, row: usize, col0: usize, values: &[f64]) {
        for (i, &v) in values.iter().enumerate() {
            self.put(row, col0 + i, || v);
        }
    }
}

/// Counts the entries (the number of structural non-zeros).
struct Count(usize);

impl Sink for Count {
    fn put(&mut self, _: usize, _: usize, _: impl FnOnce() -> f64) {
        self.0 += 1;
    }
}

/// Records (row, column) of each entry.
struct Structure<'a> {
    rows: &'a mut [usize],
    cols: &'a mut [usize],
    e: usize,
}

impl Sink for Structure<'_> {
    fn put(&mut self, row: usize, col: usize, _: impl FnOnce() -> f64) {
        self.rows[self.e] = row;
        self.cols[self.e] = col;
        self.e += 1;
    }
}

/// Writes the value of each entry.
struct Values<'a> {
    values: &'a mut [f64],
    e: usize,
}

impl Sink for Values<'_> {
    #[inline(always)]
    fn put(&mut self, _: usize, _: usize, value: impl FnOnce() -> f64) {
        self.values[self.e] = value();
        self.e += 1;
    }

    #[inline(always)]
    fn put_run(&mut self, _: usize, _: usize, values: &[f64]) {
        self.values[self.e..self.e + values.len()].copy_from_slice(values);
        self.e += values.len();
    }
}

impl<D: Dynamics> OcpNlp<D> {
    /// Assemble the NLP. `start` is the initial point in the layout's order.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        model: D,
        rk4: Rk4,
        chain: Chain,
        layout: Layout,
        x0: Vec<f64>,
        objective: Objective,
        terminal: Terminal,
        bounds: &Bounds,
        start: Vec<f64>,
    ) -> Self {
        let (nx, nu, n_int) = (layout.nx(), layout.nu(), layout.intervals);
        let n = layout.state.n;
        let ws = rk4.workspace(&model);
        let hess_ws = rk4.hessian_workspace(&model);
        let nz = nx + nu;
        let mut nlp = Self {
            exact_hessian: false,
            tapes: (0..n_int).map(|_| hess_ws.new_tape()).collect(),
            hess_ws,
            stage_h: (0..n_int).map(|_| DMatrix::zeros(nz, nz)).collect(),
            terminal_h: DMatrix::zeros(n, n),
            copies: Vec::new(),
            penalty_h: Vec::new(),
            objective_h: Vec::new(),
            epigraph: Vec::new(),
            epigraph_lambda: Vec::new(),
            kin: FrameKinematics::new(n),
            eo_jac: Matrix3xX::zeros(n),
            var_lower: vec![f64::NEG_INFINITY; layout.num_variables()],
            var_upper: vec![f64::INFINITY; layout.num_variables()],
            con_lower: vec![0.0; layout.num_constraints()],
            con_upper: vec![0.0; layout.num_constraints()],
            stage_pattern: rk4.step_pattern(nx, nu, &model.jacobian_pattern()),
            cache_x: vec![f64::NAN; layout.num_variables()],
            have_values: false,
            have_sensitivities: false,
            next: vec![0.0; n_int * nx],
            dfdx: (0..n_int).map(|_| DMatrix::zeros(nx, nx)).collect(),
            dfdu: (0..n_int).map(|_| DMatrix::zeros(nx, nu)).collect(),
            model,
            rk4,
            ws,
            chain,
            layout,
            x0,
            objective,
            terminal,
            start,
        };
        nlp.set_bounds(bounds);
        nlp.exact_hessian = {
            let mut w = DMatrix::zeros(nz, nz);
            let mut mws = nlp.model.new_workspace();
            let (xs, us) = (nlp.x0.clone(), vec![0.0; nu]);
            nlp.model
                .hessian_contraction(&mut mws, &xs, &us, &vec![1.0; nx], &mut w)
        };
        nlp.refresh_objective_hessian();
        nlp
    }

    /// Recompute the objective's constant Hessian values (after a change of
    /// the objective's terms).
    fn refresh_objective_hessian(&mut self) {
        let mut values = vec![0.0; self.hessian_nnz()];
        self.hessian_entries(
            HessianPart::Objective,
            &mut Values {
                values: &mut values,
                e: 0,
            },
        );
        self.objective_h = values;
    }

    /// Impose the terminal conditions of a scenario model's beam copies: rest
    /// as bounds on x_N, penalties as objective terms (their constant Hessian
    /// on x_N is computed here, once).
    /// A minimax epigraph (copies with [`CopyTerminal::epigraph`]) adds the
    /// variable τ ≥ 0, starting at the largest row value of the start, and
    /// one row ≤ 0 per such copy.
    pub(crate) fn set_copy_terminals(&mut self, copies: Vec<CopyTerminal>) {
        let xn = self.layout.x(self.layout.intervals);
        self.penalty_h.clear();
        for c in &copies {
            match (c.penalty, c.epigraph) {
                (None, None) => {
                    self.var_lower[xn + c.theta] = c.rest_angle;
                    self.var_upper[xn + c.theta] = c.rest_angle;
                    self.var_lower[xn + c.dtheta] = 0.0;
                    self.var_upper[xn + c.dtheta] = 0.0;
                }
                (Some(w), _) => {
                    let (ht, hv) = c.energy_curvature(w);
                    self.penalty_h.push((c.theta, ht));
                    self.penalty_h.push((c.dtheta, hv));
                }
                (None, Some(_)) => {}
            }
        }
        self.epigraph = copies
            .iter()
            .filter(|c| c.penalty.is_none() && c.epigraph.is_some())
            .copied()
            .collect();
        let nv = self.layout.num_variables();
        let nc = self.layout.num_constraints();
        let rows = self.epigraph.len();
        let extra = usize::from(rows > 0);
        self.var_lower.truncate(nv);
        self.var_upper.truncate(nv);
        self.start.truncate(nv);
        self.con_lower.truncate(nc);
        self.con_upper.truncate(nc);
        self.var_lower.resize(nv + extra, 0.0);
        self.var_upper.resize(nv + extra, f64::INFINITY);
        let tau0 = self
            .epigraph
            .iter()
            .map(|c| c.energy(c.epigraph.unwrap_or(0.0), &self.start[xn..]))
            .fold(0.0, f64::max);
        self.start.resize(nv + extra, tau0);
        self.cache_x = vec![f64::NAN; nv + extra];
        self.con_lower.resize(nc + rows, f64::NEG_INFINITY);
        self.con_upper.resize(nc + rows, 0.0);
        self.epigraph_lambda = vec![0.0; rows];
        self.have_values = false;
        self.have_sensitivities = false;
        self.copies = copies;
        self.refresh_objective_hessian();
    }

    /// Index of τ (the last variable) if there is a minimax epigraph.
    fn tau(&self) -> Option<usize> {
        (!self.epigraph.is_empty()).then(|| self.layout.num_variables())
    }

    /// The penalised beam copies' terminal energy Σ_j w_j (ω_j² (θ_{j,N} − θ*_j)²
    /// + θ̇_{j,N}²) at the variables `x`.
    fn terminal_penalty(&self, x: &[f64]) -> f64 {
        let xn = self.layout.x(self.layout.intervals);
        let penalties: f64 = self
            .copies
            .iter()
            .filter_map(|c| Some(c.energy(c.penalty?, &x[xn..])))
            .sum();
        penalties + self.tau().map_or(0.0, |t| x[t])
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The cost's weights (diag Q over x_k, diag R over u_k, ρ on the control
    /// increments), as the planner built them for this model.
    pub fn objective_weights(&self) -> &Objective {
        &self.objective
    }

    /// The model.
    pub fn model(&self) -> &D {
        &self.model
    }

    /// Replace the initial point (warm start with a previous solution's x).
    pub fn set_start(&mut self, start: &[f64]) {
        self.start.copy_from_slice(start);
    }

    /// Replace the model (e.g. new beam parameters) without rebuilding the rest;
    /// the sparsity pattern is kept, so the new model must have the same structure.
    pub fn set_model(&mut self, model: D, x0: Vec<f64>, theta_final: Option<f64>) {
        self.ws = self.rk4.workspace(&model);
        self.hess_ws = self.rk4.hessian_workspace(&model);
        for t in &mut self.tapes {
            *t = self.hess_ws.new_tape();
        }
        self.model = model;
        for (i, v) in x0.iter().enumerate() {
            self.var_lower[i] = *v;
            self.var_upper[i] = *v;
        }
        self.x0 = x0;
        if let (Some(t), Some(it)) = (theta_final, self.layout.state.theta()) {
            let off = self.layout.x(self.layout.intervals);
            self.terminal.theta = Some(t);
            self.var_lower[off + it] = t;
            self.var_upper[off + it] = t;
        }
        self.have_values = false;
        self.have_sensitivities = false;
    }

    fn set_bounds(&mut self, b: &Bounds) {
        let l = &self.layout;
        let (n, n_int) = (l.state.n, l.intervals);
        let dq = l.state.dq();
        for k in 0..n_int {
            let xo = l.x(k);
            for j in 0..n {
                self.var_lower[xo + j] = b.q_lower[j];
                self.var_upper[xo + j] = b.q_upper[j];
                self.var_lower[xo + dq + j] = -b.dq[j];
                self.var_upper[xo + dq + j] = b.dq[j];
            }
            let uo = l.u(k);
            for j in 0..n {
                let fixed = k == 0 || k + 1 == n_int;
                self.var_lower[uo + j] = if fixed { 0.0 } else { -b.u[j] };
                self.var_upper[uo + j] = if fixed { 0.0 } else { b.u[j] };
            }
        }
        // x_0 is fixed.
        for (i, v) in self.x0.iter().enumerate() {
            self.var_lower[i] = *v;
            self.var_upper[i] = *v;
        }
        // Terminal rest and beam equilibrium as bounds on x_N.
        let xn = l.x(n_int);
        if self.terminal.rest {
            for j in 0..n {
                self.var_lower[xn + dq + j] = 0.0;
                self.var_upper[xn + dq + j] = 0.0;
            }
        }
        if let (Some(theta), Some(it), Some(idt)) =
            (self.terminal.theta, l.state.theta(), l.state.dtheta())
        {
            self.var_lower[xn + it] = theta;
            self.var_upper[xn + it] = theta;
            self.var_lower[xn + idt] = 0.0;
            self.var_upper[xn + idt] = 0.0;
        }
        // Jerk rows: |u_k − u_{k−1}| ≤ du; defects and terminal rows are equalities (0).
        for k in 1..n_int {
            let r = l.jerk_row(k);
            for j in 0..n {
                self.con_lower[r + j] = -b.du[j];
                self.con_upper[r + j] = b.du[j];
            }
        }
    }

    fn update(&mut self, x: &[f64], new_x: bool, sensitivities: bool) {
        if new_x || self.cache_x != x {
            self.cache_x.copy_from_slice(x);
            self.have_values = false;
            self.have_sensitivities = false;
        }
        if self.have_sensitivities || (self.have_values && !sensitivities) {
            return;
        }
        let l = &self.layout;
        let (nx, nu) = (l.nx(), l.nu());
        let taped = self.exact_hessian && self.hess_ws.has_curvature();
        for k in 0..l.intervals {
            let xk = &x[l.x(k)..l.x(k) + nx];
            let uk = &x[l.u(k)..l.u(k) + nu];
            let next = &mut self.next[k * nx..(k + 1) * nx];
            if sensitivities && taped {
                self.rk4.step_with_sensitivities_taped(
                    &self.model,
                    &mut self.ws,
                    xk,
                    uk,
                    next,
                    &mut self.dfdx[k],
                    &mut self.dfdu[k],
                    &mut self.tapes[k],
                );
            } else if sensitivities {
                self.rk4.step_with_sensitivities(
                    &self.model,
                    &mut self.ws,
                    xk,
                    uk,
                    next,
                    &mut self.dfdx[k],
                    &mut self.dfdu[k],
                );
            } else {
                self.rk4.step(&self.model, &mut self.ws, xk, uk, next);
            }
        }
        self.have_values = true;
        self.have_sensitivities = sensitivities;
    }

    fn terminal_pose(&mut self, x: &[f64]) -> bool {
        let l = &self.layout;
        let xn = l.x(l.intervals);
        let q = &x[xn..xn + l.state.n];
        self.chain.pose_jacobian(q, &mut self.kin).is_ok()
    }
}

impl<D: Dynamics> Nlp for OcpNlp<D> {
    fn num_variables(&self) -> usize {
        self.layout.num_variables() + usize::from(!self.epigraph.is_empty())
    }

    fn num_constraints(&self) -> usize {
        self.layout.num_constraints() + self.epigraph.len()
    }

    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.var_lower);
        upper.copy_from_slice(&self.var_upper);
    }

    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.con_lower);
        upper.copy_from_slice(&self.con_upper);
    }

    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.start);
    }

    fn objective(&mut self, x: &[f64], _new_x: bool) -> Option<f64> {
        let l = &self.layout;
        let (nx, nu) = (l.nx(), l.nu());
        let o = &self.objective;
        let mut f = 0.0;
        for k in 0..l.intervals {
            let xk = &x[l.x(k)..l.x(k) + nx];
            for i in 0..nx {
                let d = xk[i] - self.x0[i];
                f += o.q[i] * d * d;
            }
            let uk = &x[l.u(k)..l.u(k) + nu];
            for j in 0..nu {
                f += o.r[j] * uk[j] * uk[j];
            }
            if k >= 1 {
                let up = &x[l.u(k - 1)..l.u(k - 1) + nu];
                for j in 0..nu {
                    let d = uk[j] - up[j];
                    f += o.rho * d * d;
                }
            }
        }
        Some(f + self.terminal_penalty(x))
    }

    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> bool {
        grad.fill(0.0);
        let l = &self.layout;
        let (nx, nu) = (l.nx(), l.nu());
        let o = &self.objective;
        for k in 0..l.intervals {
            let xo = l.x(k);
            for i in 0..nx {
                grad[xo + i] = 2.0 * o.q[i] * (x[xo + i] - self.x0[i]);
            }
            let uo = l.u(k);
            for j in 0..nu {
                grad[uo + j] += 2.0 * o.r[j] * x[uo + j];
            }
            if k >= 1 {
                let po = l.u(k - 1);
                for j in 0..nu {
                    let d = 2.0 * o.rho * (x[uo + j] - x[po + j]);
                    grad[uo + j] += d;
                    grad[po + j] -= d;
                }
            }
        }
        let xn = l.x(l.intervals);
        for c in &self.copies {
            if let Some(w) = c.penalty {
                let (gt, gv) = c.energy_gradient(w, &x[xn..]);
                grad[xn + c.theta] += gt;
                grad[xn + c.dtheta] += gv;
            }
        }
        if let Some(t) = self.tau() {
            grad[t] = 1.0;
        }
        true
    }

    fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> bool {
        self.update(x, new_x, false);
        let l = &self.layout;
        let (nx, nu) = (l.nx(), l.nu());
        for k in 0..l.intervals {
            let r = l.defect_row(k);
            let xn = &x[l.x(k + 1)..l.x(k + 1) + nx];
            for i in 0..nx {
                g[r + i] = self.next[k * nx + i] - xn[i];
            }
            if k >= 1 {
                let r = l.jerk_row(k);
                for j in 0..nu {
                    g[r + j] = x[l.u(k) + j] - x[l.u(k - 1) + j];
                }
            }
        }
        if self.layout.terminal_rows > 0 {
            if !self.terminal_pose(x) {
                return false;
            }
            let mut r = self.layout.terminal_row();
            if self.terminal.position {
                let e = self.kin.position - self.terminal.target.position;
                g[r..r + 3].copy_from_slice(e.as_slice());
                r += 3;
            }
            if self.terminal.orientation {
                let e = orientation_error(&self.kin.rotation, &self.terminal.target.rotation);
                g[r..r + 3].copy_from_slice(e.as_slice());
            }
        }
        if let Some(t) = self.tau() {
            let (r0, xn) = (
                self.layout.num_constraints(),
                self.layout.x(self.layout.intervals),
            );
            for (i, c) in self.epigraph.iter().enumerate() {
                g[r0 + i] = c.energy(c.epigraph.unwrap_or(0.0), &x[xn..]) - x[t];
            }
        }
        true
    }

    fn jacobian_nnz(&self) -> usize {
        let mut count = Count(0);
        self.jacobian_entries(&mut count);
        count.0
    }

    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        self.jacobian_entries(&mut Structure { rows, cols, e: 0 });
    }

    fn jacobian_values(&mut self, x: &[f64], new_x: bool, values: &mut [f64]) -> bool {
        self.update(x, new_x, true);
        if self.layout.terminal_rows > 0 {
            if !self.terminal_pose(x) {
                return false;
            }
            if self.terminal.orientation {
                let jw = self.kin.jacobian.fixed_rows::<3>(3);
                orientation_error_jacobian(
                    &self.kin.rotation,
                    &self.terminal.target.rotation,
                    &jw,
                    &mut self.eo_jac,
                );
            }
        }
        let mut sink = Values { values, e: 0 };
        self.jacobian_entries(&mut sink);
        debug_assert_eq!(sink.e, sink.values.len());
        true
    }

    fn has_hessian(&self) -> bool {
        self.exact_hessian
    }

    fn hessian_nnz(&self) -> usize {
        let mut count = Count(0);
        self.hessian_entries(HessianPart::Objective, &mut count);
        count.0
    }

    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        self.hessian_entries(HessianPart::Objective, &mut Structure { rows, cols, e: 0 });
    }

    fn hessian_values(
        &mut self,
        x: &[f64],
        new_x: bool,
        obj_factor: f64,
        lambda: &[f64],
        _new_lambda: bool,
        values: &mut [f64],
    ) -> bool {
        if !self.exact_hessian {
            return false;
        }
        // The forward passes with sensitivities at x, shared with the Jacobian.
        self.update(x, new_x, true);
        let l = &self.layout;
        let (nx, n_int) = (l.nx(), l.intervals);
        for k in 0..n_int {
            // Written whole by the step Hessian (no clearing).
            let h = &mut self.stage_h[k];
            let lk = &lambda[l.defect_row(k)..l.defect_row(k) + nx];
            if !self
                .rk4
                .tape_hessian(&self.model, &mut self.hess_ws, &self.tapes[k], lk, h)
            {
                return false;
            }
        }
        if l.terminal_rows > 0 {
            if !self.terminal_pose(x) {
                return false;
            }
            let r0 = self.layout.terminal_row();
            let mut r = r0;
            let lp = if self.terminal.position {
                r += 3;
                nalgebra::Vector3::new(lambda[r0], lambda[r0 + 1], lambda[r0 + 2])
            } else {
                nalgebra::Vector3::zeros()
            };
            let lo = if self.terminal.orientation {
                nalgebra::Vector3::new(lambda[r], lambda[r + 1], lambda[r + 2])
            } else {
                nalgebra::Vector3::zeros()
            };
            terminal_hessian(
                &self.kin,
                &self.terminal.target.rotation,
                &lp,
                &lo,
                &mut self.terminal_h,
            );
        }
        let r0 = self.layout.num_constraints();
        for (i, m) in self.epigraph_lambda.iter_mut().enumerate() {
            *m = lambda[r0 + i];
        }
        let mut sink = Values { values, e: 0 };
        self.hessian_entries(HessianPart::Constraints, &mut sink);
        debug_assert_eq!(sink.e, sink.values.len());
        for (v, h) in values.iter_mut().zip(&self.objective_h) {
            *v += obj_factor * h;
        }
        true
    }
}

impl<D: Dynamics> OcpNlp<D> {
    /// Every Jacobian entry, stage by stage: the jerk rows u_k − u_{k−1}, the
    /// defect rows F(x_k, u_k) − x_{k+1} (stage pattern, then −I), and the
    /// terminal rows over q_N (position, then orientation). Values read the
    /// sensitivities, the frame Jacobian and ∂e_O/∂q at the current point.
    fn jacobian_entries(&self, sink: &mut impl Sink) {
        let l = &self.layout;
        let (nx, nu) = (l.nx(), l.nu());
        for k in 0..l.intervals {
            if k >= 1 {
                let r = l.jerk_row(k);
                for j in 0..nu {
                    sink.put(r + j, l.u(k - 1) + j, || -1.0);
                    sink.put(r + j, l.u(k) + j, || 1.0);
                }
            }
            let r = l.defect_row(k);
            let (dx, du) = (&self.dfdx[k], &self.dfdu[k]);
            for &(i, c) in &self.stage_pattern {
                if c < nx {
                    sink.put(r + i, l.x(k) + c, || dx[(i, c)]);
                } else {
                    sink.put(r + i, l.u(k) + c - nx, || du[(i, c - nx)]);
                }
            }
            for i in 0..nx {
                sink.put(r + i, l.x(k + 1) + i, || -1.0);
            }
        }
        if l.terminal_rows > 0 {
            let (xn, n) = (l.x(l.intervals), l.state.n);
            let mut r = l.terminal_row();
            if self.terminal.position {
                for t in 0..3 {
                    for j in 0..n {
                        sink.put(r + t, xn + j, || self.kin.jacobian[(t, j)]);
                    }
                }
                r += 3;
            }
            if self.terminal.orientation {
                for t in 0..3 {
                    for j in 0..n {
                        sink.put(r + t, xn + j, || self.eo_jac[(t, j)]);
                    }
                }
            }
        }
        // Epigraph rows: w_j E_j(θ_{j,N}, θ̇_{j,N}) − τ (the point is the cached x).
        if let Some(t) = self.tau() {
            let (r0, xn) = (l.num_constraints(), l.x(l.intervals));
            let x = &self.cache_x[xn..];
            for (i, c) in self.epigraph.iter().enumerate() {
                let w = c.epigraph.unwrap_or(0.0);
                sink.put(r0 + i, xn + c.theta, || c.energy_gradient(w, x).0);
                sink.put(r0 + i, xn + c.dtheta, || c.energy_gradient(w, x).1);
                sink.put(r0 + i, t, || -1.0);
            }
        }
    }

    /// Every entry of the lower triangle of ∇²L, stage by stage: the dense stage
    /// block over z_k = (x_k, u_k) (RK4 curvature; the objective's diagonal),
    /// the coupling of u_k and u_{k−1} (objective only: −2ρ), the terminal
    /// block over q_N (constraints only) and the beam copies' penalty diagonal
    /// on x_N (objective only). `part` selects whose values are emitted (the
    /// structure is the same); the objective's are without σ.
    fn hessian_entries(&self, part: HessianPart, sink: &mut impl Sink) {
        let l = &self.layout;
        let (nx, nz) = (l.nx(), l.nx() + l.nu());
        let o = &self.objective;
        let objective = matches!(part, HessianPart::Objective);
        let only = |cond: bool, v: f64| if cond { v } else { 0.0 };
        for k in 0..l.intervals {
            let (off, h) = (l.x(k), &self.stage_h[k]);
            // The cost's diagonal: 2Q on x_k, 2(R + ρ·#increments) on u_k.
            let increments = usize::from(k >= 1) + usize::from(k + 1 < l.intervals);
            let cost = |i: usize| {
                if i < nx {
                    2.0 * o.q[i]
                } else {
                    2.0 * (o.r[i - nx] + o.rho * increments as f64)
                }
            };
            for r in 0..nz {
                match part {
                    // h is exactly symmetric (its triangles are mirrored), so
                    // row r up to the diagonal is column r's head, contiguous.
                    HessianPart::Constraints => {
                        sink.put_run(off + r, off, &h.as_slice()[r * nz..r * nz + r + 1]);
                    }
                    HessianPart::Objective => {
                        for c in 0..=r {
                            sink.put(off + r, off + c, || only(r == c, cost(r)));
                        }
                    }
                }
            }
            if k >= 1 {
                for j in 0..l.nu() {
                    sink.put(l.u(k) + j, l.u(k - 1) + j, || only(objective, -2.0 * o.rho));
                }
            }
        }
        if l.terminal_rows > 0 {
            let off = l.x(l.intervals);
            for r in 0..l.state.n {
                for c in 0..=r {
                    sink.put(off + r, off + c, || {
                        only(!objective, self.terminal_h[(r, c)])
                    });
                }
            }
        }
        let off = l.x(l.intervals);
        for &(i, h) in &self.penalty_h {
            sink.put(off + i, off + i, || only(objective, h));
        }
        // Epigraph rows (constraints only): λ_j times their constant diagonal
        // curvature.
        for (c, &m) in self.epigraph.iter().zip(&self.epigraph_lambda) {
            let (ht, hv) = c.energy_curvature(c.epigraph.unwrap_or(0.0));
            sink.put(off + c.theta, off + c.theta, || only(!objective, m * ht));
            sink.put(off + c.dtheta, off + c.dtheta, || only(!objective, m * hv));
        }
    }
}
