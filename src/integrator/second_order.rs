//! ∇²_z(λᵀF) of one RK4 step by the second-order adjoint of the module docs:
//! the forward pass is the first-order one ([`Rk4::propagate`]) recording every
//! stage, then a reverse pass for the stage adjoints k̄_j and the contraction
//! Σ_j Y_jᵀ W_j Y_j with W_j = Σ_c k̄_{j,c} ∇²f_c(y_j, u) from the model.

// Index loops mirror the maths (stages, rows, columns of several arrays at once).
#![allow(clippy::needless_range_loop)]

use super::first_order::StageRecord;
use super::propagate::{Lane, lanes};
use super::{Rk4, Rk4Workspace, rk4};
use crate::model::{DoubleIntegrator, Dynamics};
use nalgebra::DMatrix;
use std::sync::Arc;

/// Which entries of a forward pass the adjoint reads, derived once from the
/// model's declared patterns.
#[derive(Debug)]
struct TapeStructure {
    nx: usize,
    nu: usize,
    /// Structural non-zeros (row, column) of A = ∂f/∂x, by rows.
    a_entries: Vec<(usize, usize)>,
    /// Where each of `a_entries` is in A's column-major storage.
    a_offsets: Vec<usize>,
    /// Per stage j: the structural non-zeros (row, column) of
    /// Y_j = ∂(y_j, u)/∂z in rows of curved variables only (the others meet a
    /// zero row and column of W_j), column by column.
    y_entries: Vec<Vec<(usize, usize)>>,
    /// Per stage: where column c's entries start in `y_entries` (nz + 1).
    y_col_ptr: Vec<Vec<usize>>,
    /// Per stage and entry of `y_entries`: its place in the forward pass's
    /// flattened sensitivity lanes, `None` for the constant u rows.
    y_sources: Vec<Vec<Option<usize>>>,
    /// Per row r of W: the lanes [lo, hi) of z (four columns each) that hold
    /// its structural non-zeros ([`Dynamics::hessian_pattern`]), (0, 0) for
    /// a zero row; the products with W skip the other lanes.
    w_lanes: Vec<(usize, usize)>,
    /// The model's double integrator, if it declares one that its Jacobian
    /// pattern confirms: then `y_entries` holds only the rows of the other
    /// curved variables and the contraction runs by blocks ([`ArmProduct`]).
    arm: Option<ArmBlocks>,
    /// [`Dynamics::saved_point_len`] of the model.
    point_len: usize,
}

/// The largest double integrator contracted by blocks ([`ArmProduct`] has
/// fixed-size kernels up to it); a larger one takes the entry-wise product.
const MAX_ARM: usize = 8;

/// The block structure of Y_j for a model's double integrator
/// ([`Dynamics::double_integrator`]): with the groups P (positions), V
/// (velocities) and U (their inputs) of z, the stage values are exactly
/// p_j = p + α_j v + β_j u, v_j = v + γ_j u, u_j = u, i.e. Y_j restricted to
/// the groups is T_j ⊗ I_n with T_j = [[1, α_j, β_j], [0, 1, γ_j], [0, 0, 1]].
#[derive(Debug)]
struct ArmBlocks {
    n: usize,
    /// Index in z of the first entry of P, V and U (increasing).
    start: [usize; 3],
    /// Per stage j: (α_j, β_j, γ_j).
    coef: Vec<[f64; 3]>,
    /// W's block between groups a and b may be non-zero (from the pattern).
    w_block: [[bool; 3]; 3],
    /// The curved variables of z outside the groups (their rows of Y_j are
    /// the tape's).
    others: Vec<usize>,
    /// Per stage and entry of `y_entries`: its place o·nz + c in the dense
    /// rows of the other variables ([`padded`] apart).
    y_dense: Vec<Vec<usize>>,
    /// The layout of [`Octets`] fits (seven joints, z = [q θ | q̇ θ̇ | u]):
    /// W's block between octets a and b may be non-zero; `None` otherwise.
    octets: Option<[[bool; 3]; 3]>,
}

impl ArmBlocks {
    /// The groups if `arm` agrees with the Jacobian pattern (rows P depend on
    /// V alone, one to one, rows V on U alone), else `None`.
    fn new(
        arm: DoubleIntegrator,
        nx: usize,
        nu: usize,
        jac: &crate::model::JacobianPattern,
        curved_var: &[bool],
        hessian_pattern: &[(usize, usize)],
    ) -> Option<Self> {
        let DoubleIntegrator {
            n,
            position: p,
            velocity: v,
            input,
        } = arm;
        let fits = (1..=MAX_ARM).contains(&n) && p + n <= v && v + n <= nx && input + n <= nu;
        if !fits {
            return None;
        }
        let in_p = |r: usize| (p..p + n).contains(&r);
        let in_v = |r: usize| (v..v + n).contains(&r);
        let mut seen = vec![false; 2 * n];
        for &(r, c) in &jac.dfdx {
            if in_v(r) || (in_p(r) && c != v + r - p) {
                return None;
            }
            if in_p(r) {
                seen[r - p] = true;
            }
        }
        for &(r, c) in &jac.dfdu {
            if in_p(r) || (in_v(r) && c != input + r - v) {
                return None;
            }
            if in_v(r) {
                seen[n + r - v] = true;
            }
        }
        if seen.iter().any(|s| !s) {
            return None;
        }
        let start = [p, v, nx + input];
        let group = |i: usize| (0..3).find(|&g| (start[g]..start[g] + n).contains(&i));
        let mut w_block = [[false; 3]; 3];
        for &(i, j) in hessian_pattern {
            if let (Some(a), Some(b)) = (group(i), group(j)) {
                w_block[a][b] = true;
                w_block[b][a] = true;
            }
        }
        let others: Vec<usize> = (0..nx + nu)
            .filter(|&i| curved_var[i] && group(i).is_none())
            .collect();
        // Octets: P, V, U each padded by the variable after it to eight lanes;
        // that variable of V (θ̇ for the setup) and the pad carry no curvature.
        let fits_octets = n == OCTET - 1
            && start == [0, OCTET, 2 * OCTET]
            && nx + nu == 3 * OCTET - 1
            && others.iter().all(|&o| o == OCTET - 1)
            && !curved_var[2 * OCTET - 1];
        let octets = fits_octets.then(|| {
            let mut blocks = [[false; 3]; 3];
            for &(i, j) in hessian_pattern {
                blocks[i / OCTET][j / OCTET] = true;
                blocks[j / OCTET][i / OCTET] = true;
            }
            blocks
        });
        Some(Self {
            n,
            start,
            coef: Vec::new(),
            w_block,
            others,
            y_dense: Vec::new(),
            octets,
        })
    }

    /// Whether z's variable `i` is in one of the groups.
    fn contains(&self, i: usize) -> bool {
        self.start.iter().any(|&s| (s..s + self.n).contains(&i))
    }
}

/// What the second-order adjoint needs of one forward pass at (x, u): the
/// input u, the stage inputs y_j, the values of A_j and of Y_j on their
/// structural non-zeros. Recorded by [`Rk4::step_with_sensitivities_taped`],
/// so that the Hessian at the point of a Jacobian does not repeat the forward
/// pass ([`Rk4::tape_hessian`]). Made by [`Rk4HessianWorkspace::new_tape`].
#[derive(Debug, Clone)]
pub struct Rk4Tape {
    structure: Arc<TapeStructure>,
    u: Vec<f64>,
    y: Vec<Vec<f64>>,
    a: Vec<Vec<f64>>,
    y_values: Vec<Vec<f64>>,
    /// Per stage: what the model kept of its evaluation there
    /// ([`Dynamics::save_point`]).
    points: Vec<Vec<f64>>,
}

impl Rk4Tape {
    fn new(structure: Arc<TapeStructure>) -> Self {
        let (nx, nu) = (structure.nx, structure.nu);
        let y_values = structure
            .y_entries
            .iter()
            .map(|e| {
                e.iter()
                    .map(|&(r, _)| if r >= nx { 1.0 } else { 0.0 })
                    .collect()
            })
            .collect();
        let m = structure.y_entries.len();
        Self {
            u: vec![0.0; nu],
            y: vec![vec![0.0; nx]; m],
            a: vec![vec![0.0; structure.a_entries.len()]; m],
            points: vec![vec![0.0; structure.point_len]; m],
            y_values,
            structure,
        }
    }

    /// Record one stage of the forward pass.
    fn record<D: Dynamics>(&mut self, model: &D, rec: StageRecord<'_, D::Workspace>) {
        let st = &*self.structure;
        self.y[rec.j].copy_from_slice(rec.state);
        if st.point_len > 0 {
            model.save_point(rec.model, &mut self.points[rec.j]);
        }
        let a = rec.dfdx.as_slice();
        for (v, &o) in self.a[rec.j].iter_mut().zip(&st.a_offsets) {
            *v = a[o];
        }
        debug_assert_eq!(rec.lanes, lanes(st.nx, self.u.len()));
        let sens = rec.sensitivity.as_flattened();
        for (v, src) in self.y_values[rec.j].iter_mut().zip(&st.y_sources[rec.j]) {
            if let Some(o) = *src {
                *v = sens[o];
            }
        }
    }
}

/// Scratch memory for [`Rk4::step_hessian`] and [`Rk4::tape_hessian`]
/// (allocated once), with the structure of the stages derived from the model's
/// declared patterns.
pub struct Rk4HessianWorkspace<W> {
    /// The tape of [`Rk4::step_hessian`]'s own forward pass.
    tape: Rk4Tape,
    adjoint: Adjoint<W>,
}

/// The reverse pass and the contraction's scratch.
struct Adjoint<W> {
    /// The first-order workspace (its model workspace is used for ∇²f too).
    first: Rk4Workspace<W>,
    /// Some variable of z appears in the model's curvature
    /// ([`Dynamics::hessian_pattern`]); if not, ∇²(λᵀF) = 0.
    curved: bool,
    kbar: Vec<Vec<f64>>,
    w: DMatrix<f64>,
    /// Scratch of [`StageProduct`] in rows of [`product_stride`] lanes: W's
    /// rows, U = Yᵀ W by rows (padded to four rows per lane of columns) and Uᵀ.
    w_rows: Vec<Lane>,
    u_rows: Vec<Lane>,
    ut_rows: Vec<Lane>,
    /// Σ_j Y_jᵀ W_j Y_j by columns in lanes (the lower triangle is read).
    acc: Vec<Lane>,
    /// The same sum by blocks ([`ArmProduct`]), column-major with columns
    /// [`padded`]`(nz)` apart, and its
    /// scratch: the dense stage rows of Y of the other curved variables and
    /// the vectors h_o of their rank-two terms.
    dense: Vec<f64>,
    /// W by octets for [`Octets`] (column c's octet g at 3c + g, the pad
    /// lane zero).
    w_octets: Vec<[f64; OCTET]>,
    yo: Vec<f64>,
    ho: Vec<f64>,
    xbar: Vec<f64>,
    ybar: Vec<f64>,
}

impl<W> Adjoint<W> {
    /// W_j = Σ_c k̄_{j,c} ∇²f_c at stage j of `tape` into `self.w`; false if the
    /// model could not evaluate it (non-finite input).
    fn stage_curvature<D: Dynamics<Workspace = W>>(
        &mut self,
        model: &D,
        tape: &Rk4Tape,
        j: usize,
    ) -> bool {
        model.hessian_contraction_saved(
            &mut self.first.model,
            &tape.points[j],
            &tape.y[j],
            &tape.u,
            &self.kbar[j],
            &mut self.w,
        )
    }
}

impl<W> Rk4HessianWorkspace<W> {
    /// A tape for [`Rk4::step_with_sensitivities_taped`] with this model and M.
    pub fn new_tape(&self) -> Rk4Tape {
        Rk4Tape::new(self.tape.structure.clone())
    }

    /// False if the model declares no curvature (f affine): every step
    /// Hessian is zero and nothing needs taping.
    pub fn has_curvature(&self) -> bool {
        self.adjoint.curved
    }

    /// True when the model's [`Dynamics::double_integrator`] was accepted
    /// (it agrees with the Jacobian pattern), so ∇²f is contracted by n×n
    /// blocks; false on the entry-wise path.
    pub fn contracts_by_blocks(&self) -> bool {
        self.tape.structure.arm.is_some()
    }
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
        let hessian_pattern = model.hessian_pattern();
        let mut arm = model
            .double_integrator()
            .and_then(|a| ArmBlocks::new(a, nx, nu, &jac, &curved_var, &hessian_pattern));
        // With a double integrator only the other curved rows are taped.
        let taped = |r: usize| curved_var[r] && arm.as_ref().is_none_or(|a| !a.contains(r));
        let mut y_entries = vec![Vec::new(); m];
        self.sensitivity_structure(nx, nu, &jac, |j, dx| {
            let e: &mut Vec<(usize, usize)> = &mut y_entries[j];
            for c in 0..nz {
                e.extend(
                    (0..nx)
                        .filter(|&r| taped(r) && dx[r * nz + c])
                        .map(|r| (r, c)),
                );
                // The u rows of Y are [0 | I].
                if c >= nx && taped(c) {
                    e.push((c, c));
                }
            }
        });
        if let Some(a) = &mut arm {
            a.coef = self.double_integrator_stages();
            a.y_dense = y_entries
                .iter()
                .map(|e| {
                    e.iter()
                        .map(|&(r, c)| {
                            let o = a.others.iter().position(|&i| i == r);
                            o.expect("a taped row is another curved variable") * padded(nz) + c
                        })
                        .collect()
                })
                .collect();
        }
        let first = self.workspace(model);
        let mut w_lanes = vec![(usize::MAX, 0); nz];
        for &(i, j) in &hessian_pattern {
            if i < nz && j < nz {
                for (r, c) in [(i, j), (j, i)] {
                    let (lo, hi) = &mut w_lanes[r];
                    *lo = (*lo).min(c / 4);
                    *hi = (*hi).max(c / 4 + 1);
                }
            }
        }
        for range in &mut w_lanes {
            if range.0 > range.1 {
                *range = (0, 0);
            }
        }
        let y_sources = y_entries
            .iter()
            .map(|e| {
                e.iter()
                    .map(|&(r, c)| (r < nx).then(|| first.sensitivity_offset(r, c)))
                    .collect()
            })
            .collect();
        let y_col_ptr = y_entries
            .iter()
            .map(|e| {
                let mut ptr = vec![0; nz + 1];
                for &(_, c) in e {
                    ptr[c + 1] += 1;
                }
                for c in 0..nz {
                    ptr[c + 1] += ptr[c];
                }
                ptr
            })
            .collect();
        let ps = product_stride(nz);
        let (blocks, others) = (arm.is_some(), arm.as_ref().map_or(0, |a| a.others.len()));
        let octets = arm.as_ref().is_some_and(|a| a.octets.is_some());
        let curved = curved_var.iter().any(|&v| v);
        let structure = Arc::new(TapeStructure {
            nx,
            nu,
            // An affine model's Hessian needs nothing of its points.
            point_len: if curved { model.saved_point_len() } else { 0 },
            a_offsets: a_entries.iter().map(|&(r, c)| c * nx + r).collect(),
            a_entries,
            y_entries,
            y_col_ptr,
            y_sources,
            w_lanes,
            arm,
        });
        Rk4HessianWorkspace {
            tape: Rk4Tape::new(structure),
            adjoint: Adjoint {
                first,
                curved,
                kbar: vec![vec![0.0; nx]; m],
                w: DMatrix::zeros(nz, nz),
                w_rows: vec![[0.0; 4]; nz * ps],
                u_rows: vec![[0.0; 4]; 4 * ps * ps],
                ut_rows: vec![[0.0; 4]; 4 * ps * ps],
                acc: vec![[0.0; 4]; nz * ps],
                dense: vec![0.0; if blocks { padded(nz) * padded(nz) } else { 0 }],
                w_octets: vec![[0.0; OCTET]; if octets { 9 * OCTET } else { 0 }],
                yo: vec![0.0; others * padded(nz)],
                ho: vec![0.0; others * padded(nz)],
                xbar: vec![0.0; nx],
                ybar: vec![0.0; nx],
            },
        }
    }

    /// [`Rk4::step_with_sensitivities`] that also records what
    /// [`Rk4::tape_hessian`] needs at (x, u) into `tape` (from
    /// [`Rk4HessianWorkspace::new_tape`] for the same model and M).
    ///
    /// # Panics
    /// As [`Rk4::step_with_sensitivities`], or if the tape is for another M.
    #[allow(clippy::too_many_arguments)]
    pub fn step_with_sensitivities_taped<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Rk4Workspace<D::Workspace>,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
        tape: &mut Rk4Tape,
    ) {
        assert!(
            tape.y.len() == 4 * self.substeps && tape.u.len() == u.len(),
            "Rk4: tape for {} stages and {} inputs, expected {} and {}; make it with this \
             integrator's hessian workspace",
            tape.y.len(),
            tape.u.len(),
            4 * self.substeps,
            u.len()
        );
        tape.u.copy_from_slice(u);
        self.sensitivities_recording(model, ws, x, u, x_next, dfdx, dfdu, |rec| {
            tape.record(model, rec)
        });
    }

    /// ∇²_z(λᵀF)(x, u), z = (x, u), written into `out` ((nx+nu)×(nx+nu),
    /// full symmetric, every entry overwritten); `lambda` has nx entries. Returns false if the model has no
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
        ws.adjoint.first.check(x.len(), u.len(), lambda.len());
        if ws.adjoint.curved {
            // Forward pass: stage inputs, model Jacobians and input sensitivities.
            let tape = &mut ws.tape;
            tape.u.copy_from_slice(u);
            self.propagate(model, &mut ws.adjoint.first, x, u, |rec| {
                tape.record(model, rec)
            });
        }
        self.contract(model, &mut ws.adjoint, &ws.tape, lambda, out)
    }

    fn check_hessian_output<D: Dynamics>(&self, model: &D, tape: &Rk4Tape, out: &DMatrix<f64>) {
        let nz = model.nx() + model.nu();
        assert!(
            tape.y.len() == 4 * self.substeps && out.shape() == (nz, nz),
            "Rk4::step_hessian: workspace for {} stages and out {:?}, expected {} and ({nz}, {nz}); \
             build the workspace with this integrator",
            tape.y.len(),
            out.shape(),
            4 * self.substeps
        );
    }

    /// [`Rk4::step_hessian`] at the point of a recorded forward pass
    /// ([`Rk4::step_with_sensitivities_taped`]): the reverse pass and the
    /// contraction only, written into `out` (every entry).
    ///
    /// # Panics
    /// If the lengths do not match the model and M the workspace was built for.
    pub fn tape_hessian<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Rk4HessianWorkspace<D::Workspace>,
        tape: &Rk4Tape,
        lambda: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        self.contract(model, &mut ws.adjoint, tape, lambda, out)
    }

    /// The reverse pass and Σ_j Y_jᵀ W_j Y_j from a tape.
    fn contract<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Adjoint<D::Workspace>,
        tape: &Rk4Tape,
        lambda: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let (nx, nu) = (model.nx(), model.nu());
        let nz = nx + nu;
        ws.first.check(nx, tape.u.len(), lambda.len());
        self.check_hessian_output(model, tape, out);
        if !ws.curved {
            // f affine: ∇²(λᵀF) = 0.
            out.as_mut_slice().fill(0.0);
            return true;
        }
        let hs = self.substep_length();
        let st = &*tape.structure;
        // Reverse pass: adjoints k̄_j of every stage output.
        ws.xbar.copy_from_slice(lambda);
        for m in (0..self.substeps).rev() {
            let base = 4 * m;
            for s in 0..4 {
                let c = hs / 6.0 * rk4::WEIGHTS[s];
                for (k, &x) in ws.kbar[base + s].iter_mut().zip(&ws.xbar) {
                    *k = c * x;
                }
            }
            for s in (0..4).rev() {
                let j = base + s;
                // ȳ_j = A_jᵀ k̄_j
                ws.ybar.fill(0.0);
                let (before, rest) = ws.kbar.split_at_mut(j);
                let kbar = &rest[0];
                for (&(r, c), &av) in st.a_entries.iter().zip(&tape.a[j]) {
                    let kb = kbar[r];
                    if kb != 0.0 {
                        ws.ybar[c] += av * kb;
                    }
                }
                for (x, &y) in ws.xbar.iter_mut().zip(&ws.ybar) {
                    *x += y;
                }
                if s > 0 {
                    let c = hs * rk4::NODES[s];
                    for (k, &y) in before[j - 1].iter_mut().zip(&ws.ybar) {
                        *k += c * y;
                    }
                }
            }
        }
        if let Some(arm) = &st.arm {
            return self.contract_blocks(model, ws, tape, arm, out);
        }
        // Σ_j Y_jᵀ W_j Y_j, lower triangle.
        ws.acc.fill([0.0; 4]);
        for j in 0..4 * self.substeps {
            if !ws.stage_curvature(model, tape, j) {
                return false;
            }
            let (ptr, ent) = (&st.y_col_ptr[j], &st.y_entries[j]);
            let product = StageProduct {
                nz,
                w: ws.w.as_slice(),
                w_lanes: &st.w_lanes,
                w_rows: &mut ws.w_rows,
                u: &mut ws.u_rows,
                ut: &mut ws.ut_rows,
                acc: &mut ws.acc,
                ptr,
                ent,
                val: &tape.y_values[j],
            };
            run(product, ws.first.simd);
        }
        store_symmetric(ws.acc.as_flattened(), 4 * product_stride(nz), out);
        true
    }

    /// Σ_j Y_jᵀ W_j Y_j by the blocks of the model's double integrator
    /// ([`ArmProduct`]), the adjoints k̄_j already in `ws`, written into `out`.
    fn contract_blocks<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Adjoint<D::Workspace>,
        tape: &Rk4Tape,
        arm: &ArmBlocks,
        out: &mut DMatrix<f64>,
    ) -> bool {
        let nz = model.nx() + model.nu();
        ws.dense.fill(0.0);
        for j in 0..4 * self.substeps {
            if !ws.stage_curvature(model, tape, j) {
                return false;
            }
            ws.yo.fill(0.0);
            for (&o, &v) in arm.y_dense[j].iter().zip(&tape.y_values[j]) {
                ws.yo[o] = v;
            }
            if let Some(blocks) = arm.octets {
                let product = Octets {
                    coef: arm.coef[j],
                    blocks,
                    w: ws.w.as_slice().try_into().expect("W is 23×23"),
                    w_octets: as_octets(&mut ws.w_octets),
                    theta: ws.yo.as_slice().try_into().ok(),
                    acc: ws.dense.as_mut_slice().try_into().expect("acc is 24×24"),
                };
                run(product, ws.first.simd);
                continue;
            }
            let product = ArmProduct {
                nz,
                arm,
                coef: arm.coef[j],
                w: ws.w.as_slice(),
                yo: &ws.yo,
                ho: &mut ws.ho,
                acc: &mut ws.dense,
            };
            run(product, ws.first.simd);
        }
        store_symmetric(&ws.dense, padded(nz), out);
        true
    }

    /// (α_j, β_j, γ_j) of every stage j for a double integrator p' = v,
    /// v' = u ([`ArmBlocks`]): the sensitivity recursion of
    /// [`Rk4::propagate`] on its rows p = [1, α, β], v = [0, 1, γ] over
    /// (p, v, u), with the same operations.
    fn double_integrator_stages(&self) -> Vec<[f64; 3]> {
        let delta = self.substep_length();
        let mut s = [0.0; 3];
        let mut out = Vec::with_capacity(4 * self.substeps);
        for _ in 0..self.substeps {
            let (mut x, mut acc) = (s, [0.0; 3]);
            for i in 0..4 {
                out.push(x);
                // ∂k: the p row is X's v row [0, 1, γ], the v row is [0, 0, 1].
                let dk = [1.0, x[2], 1.0];
                for k in 0..3 {
                    acc[k] = if i == 0 {
                        dk[k]
                    } else {
                        acc[k] + rk4::WEIGHTS[i] * dk[k]
                    };
                }
                if i < 3 {
                    let c = rk4::NODES[i + 1] * delta;
                    x = std::array::from_fn(|k| s[k] + c * dk[k]);
                }
            }
            let f = delta / 6.0;
            for k in 0..3 {
                s[k] += f * acc[k];
            }
        }
        out
    }
}

/// nz rounded up to whole lanes of four: the column stride of
/// [`ArmProduct`]'s accumulator and rows.
fn padded(nz: usize) -> usize {
    nz.div_ceil(4) * 4
}

/// `out` = the symmetric matrix whose lower triangle is that of `acc`
/// (columns `stride` apart): every entry is written once, so `out` needs
/// no clearing before.
fn store_symmetric(acc: &[f64], stride: usize, out: &mut DMatrix<f64>) {
    let nz = out.nrows();
    let o = out.as_mut_slice();
    for (c, a) in acc.chunks(stride).take(nz).enumerate() {
        let a = &a[c..nz];
        // Column c from the diagonal down, then its mirror along row c.
        o[c * nz + c..(c + 1) * nz].copy_from_slice(a);
        for (col, &v) in o.chunks_exact_mut(nz).skip(c + 1).zip(&a[1..]) {
            col[c] = v;
        }
    }
}

/// acc += Y_jᵀ W_j Y_j for one stage by the blocks of [`ArmBlocks`] (lower
/// triangle exact; W column-major nz×nz, acc column-major and the rows
/// y_o, h_o with [`padded`]`(nz)` entries per column or row, the padding
/// zero). With A the rows of the
/// groups and O those of the other curved variables (Y_A = T ⊗ I_n):
///
/// Yᵀ W Y = Y_Aᵀ W_AA Y_A + Σ_o (y_o h_oᵀ + h_o y_oᵀ),
/// h_o = Y_Aᵀ W[A, o] + ½ Σ_o' W[o', o] y_o',
///
/// y_o the stage row of Y of variable o; the first term by n×n blocks,
/// (Y_Aᵀ W_AA Y_A)[G_c, G_d] = Σ_{a ≤ c, b ≤ d} T[a, c] T[b, d] W[G_a, G_b].
struct ArmProduct<'a> {
    nz: usize,
    arm: &'a ArmBlocks,
    coef: [f64; 3],
    w: &'a [f64],
    /// The rows y_o (others × nz).
    yo: &'a [f64],
    /// Scratch for the h_o (others × nz).
    ho: &'a mut [f64],
    acc: &'a mut [f64],
}

impl Kernel for ArmProduct<'_> {
    #[inline(always)]
    fn body(self) {
        match self.arm.n {
            1 => self.body_n::<1>(),
            2 => self.body_n::<2>(),
            3 => self.body_n::<3>(),
            4 => self.body_n::<4>(),
            5 => self.body_n::<5>(),
            6 => self.body_n::<6>(),
            7 => self.body_n::<7>(),
            8 => self.body_n::<8>(),
            n => unreachable!("ArmBlocks admits n ≤ {MAX_ARM}, not {n}"),
        }
    }
}

impl ArmProduct<'_> {
    /// The product for n = N (fixed-size columns of the blocks, unrolled).
    #[inline(always)]
    fn body_n<const N: usize>(self) {
        let Self {
            nz,
            arm,
            coef: [alpha, beta, gamma],
            w,
            yo,
            ho,
            acc,
        } = self;
        let (g, ld) = (arm.start, padded(nz));
        let t = [[1.0, alpha, beta], [0.0, 1.0, gamma], [0.0, 0.0, 1.0]];
        let column = |m: &[f64], stride: usize, row: usize, col: usize| -> [f64; N] {
            m[col * stride + row..col * stride + row + N]
                .try_into()
                .expect("a block column has N entries")
        };
        for c in 0..3 {
            for d in 0..=c {
                // The terms T[a, c] T[b, d] W[G_a, G_b] of block (c, d).
                let mut terms = [(0.0, 0, 0); 9];
                let mut count = 0;
                for a in 0..=c {
                    for b in 0..=d {
                        if arm.w_block[a][b] {
                            terms[count] = (t[a][c] * t[b][d], g[a], g[b]);
                            count += 1;
                        }
                    }
                }
                for k in 0..N {
                    let mut s = column(acc, ld, g[c], g[d] + k);
                    for &(f, ra, cb) in &terms[..count] {
                        let x = column(w, nz, ra, cb + k);
                        for i in 0..N {
                            s[i] += f * x[i];
                        }
                    }
                    let at = (g[d] + k) * ld + g[c];
                    acc[at..at + N].copy_from_slice(&s);
                }
            }
        }
        let others = &arm.others;
        for (o, &ro) in others.iter().enumerate() {
            let h = &mut ho[o * ld..(o + 1) * ld];
            h.fill(0.0);
            for c in 0..3 {
                let mut s = [0.0; N];
                for a in 0..=c {
                    let (f, x) = (t[a][c], column(w, nz, g[a], ro));
                    for i in 0..N {
                        s[i] += f * x[i];
                    }
                }
                h[g[c]..g[c] + N].copy_from_slice(&s);
            }
            let wcol = &w[ro * nz..(ro + 1) * nz];
            for (o2, &ro2) in others.iter().enumerate() {
                let (f, y) = (0.5 * wcol[ro2], &yo[o2 * ld..(o2 + 1) * ld]);
                for i in 0..ld {
                    h[i] += f * y[i];
                }
            }
        }
        // By whole lanes from the one holding row c (the rows above c in it
        // are upper-triangle entries, never read).
        for o in 0..others.len() {
            let (y, h) = (&yo[o * ld..(o + 1) * ld], &ho[o * ld..(o + 1) * ld]);
            for (c, col) in acc.chunks_exact_mut(ld).take(nz).enumerate() {
                let (yc, hc) = (y[c], h[c]);
                let from = 4 * (c / 4);
                let rows = col[from..].as_chunks_mut::<4>().0.iter_mut().zip(
                    y[from..]
                        .as_chunks::<4>()
                        .0
                        .iter()
                        .zip(h[from..].as_chunks::<4>().0),
                );
                for (x, (yl, hl)) in rows {
                    *x = std::array::from_fn(|q| x[q] + (yl[q] * hc + hl[q] * yc));
                }
            }
        }
    }
}

/// Lanes per octet of [`Octets`].
const OCTET: usize = 8;

/// The octets of W as a fixed-size array.
fn as_octets(w: &mut [[f64; OCTET]]) -> &mut [[f64; OCTET]; 9 * OCTET] {
    w.try_into()
        .expect("W by octets is 24 columns of three octets")
}

/// [`ArmProduct`] for seven joints with z = (q, θ, q̇, θ̇, u), nz = 23, by
/// octets of lanes: P' = [q θ], V' = [q̇ θ̇], U' = [u pad] (the pad a zero
/// row and column of W, θ̇ one by [`ArmBlocks::new`]). With the stage
/// rows of Y taken as T ⊗ I₈ on the octets (exact on the q, q̇ and u rows;
/// the θ̇ and pad rows meet zero rows of W), only θ's row differs from it,
/// by d = y_θ − (e_θ + α e_θ̇ + β e_pad), so
///
/// Yᵀ W Y = Y'ᵀ W Y' + h dᵀ + d hᵀ,  h = Y'ᵀ W[:, θ] + ½ W[θ, θ] d,
///
/// Y' = T ⊗ I₈: the octet blocks of [`ArmProduct`] with whole registers and
/// fixed indices, then one rank-two term. On the q, q̇ and u entries the
/// operations are those of [`ArmProduct`].
struct Octets<'a> {
    coef: [f64; 3],
    /// W's octet block (a, b) may be non-zero.
    blocks: [[bool; 3]; 3],
    /// W column-major, 23×23.
    w: &'a [f64; 23 * 23],
    /// Scratch: W by octets (column c's octet g at 3c + g, pad lanes zero).
    w_octets: &'a mut [[f64; OCTET]; 9 * OCTET],
    /// θ's dense stage row of Y (24 entries, the pad zero), `None` if θ
    /// carries no curvature.
    theta: Option<&'a [f64; 3 * OCTET]>,
    /// The sum by columns of 24 entries (24 columns).
    acc: &'a mut [f64; 9 * OCTET * OCTET],
}

impl Kernel for Octets<'_> {
    #[inline(always)]
    fn body(self) {
        let Self {
            coef: [alpha, beta, gamma],
            blocks,
            w,
            w_octets: wo,
            theta,
            acc,
        } = self;
        const NZ: usize = 3 * OCTET - 1;
        for c in 0..NZ {
            for g in 0..3 {
                let len = if g == 2 { OCTET - 1 } else { OCTET };
                let at = c * NZ + g * OCTET;
                wo[3 * c + g][..len].copy_from_slice(&w[at..at + len]);
            }
        }
        let acc = as_octets_flat(acc);
        let t = [[1.0, alpha, beta], [0.0, 1.0, gamma], [0.0, 0.0, 1.0]];
        for c in 0..3 {
            for d in 0..=c {
                // The terms T[a, c] T[b, d] W[G_a, G_b] of block (c, d), with
                // the place of W[G_a, G_b]'s first column.
                let mut terms = [(0.0, 0); 9];
                let mut count = 0;
                for a in 0..=c {
                    for b in 0..=d {
                        if blocks[a][b] {
                            terms[count] = (t[a][c] * t[b][d], 3 * OCTET * b + a);
                            count += 1;
                        }
                    }
                }
                // Four columns at a time (their sums held in registers),
                // each entry's terms in the order of ArmProduct.
                for k0 in [0, OCTET / 2] {
                    let at = 3 * (OCTET * d + k0) + c;
                    let mut s: [[f64; OCTET]; 4] = std::array::from_fn(|q| acc[at + 3 * q]);
                    for &(f, first) in &terms[..count] {
                        let x = &wo[first + 3 * k0..][..10];
                        for q in 0..4 {
                            for i in 0..OCTET {
                                s[q][i] += f * x[3 * q][i];
                            }
                        }
                    }
                    for (q, s) in s.iter().enumerate() {
                        acc[at + 3 * q] = *s;
                    }
                }
            }
        }
        let Some(y) = theta else { return };
        let th = OCTET - 1;
        let mut d = *y;
        d[th] -= 1.0;
        d[2 * OCTET - 1] -= alpha;
        d[3 * OCTET - 1] -= beta;
        // h = Y'ᵀ W[:, θ] + ½ W[θ, θ] d, octet by octet as ArmProduct's h_o.
        let v = [wo[3 * th], wo[3 * th + 1], wo[3 * th + 2]];
        let f = 0.5 * v[0][th];
        let mut h = [0.0; 3 * OCTET];
        for c in 0..3 {
            let mut s = [0.0; OCTET];
            for a in 0..=c {
                for i in 0..OCTET {
                    s[i] += t[a][c] * v[a][i];
                }
            }
            h[c * OCTET..(c + 1) * OCTET].copy_from_slice(&s);
        }
        for i in 0..3 * OCTET {
            h[i] += f * d[i];
        }
        // By whole octets from the one holding row c.
        for c in 0..3 * OCTET {
            let (dc, hc) = (d[c], h[c]);
            for g in c / OCTET..3 {
                let x = &mut acc[3 * c + g];
                for i in 0..OCTET {
                    let r = g * OCTET + i;
                    x[i] += d[r] * hc + h[r] * dc;
                }
            }
        }
    }
}

/// A column-major 24×24 matrix by octets (column c's octet g at 3c + g).
fn as_octets_flat(m: &mut [f64; 9 * OCTET * OCTET]) -> &mut [[f64; OCTET]; 9 * OCTET] {
    let (octets, rest) = m.as_chunks_mut::<OCTET>();
    debug_assert!(rest.is_empty());
    octets.try_into().expect("24 columns of three octets")
}

/// A stage product with an AVX2 + FMA build ([`run`]).
trait Kernel: Sized {
    fn body(self);
}

/// Run `kernel` compiled for AVX2 and FMA if `simd` (same operations, so the
/// same values), else as is.
fn run<K: Kernel>(kernel: K, simd: bool) {
    #[cfg(target_arch = "x86_64")]
    if simd {
        #[target_feature(enable = "avx2,fma")]
        fn avx2<K: Kernel>(kernel: K) {
            kernel.body();
        }
        // SAFETY: `simd` is only true when AVX2 and FMA were detected at
        // run time (`crate::simd::available`).
        unsafe { avx2(kernel) };
        return;
    }
    let _ = simd;
    kernel.body();
}

/// Lanes per block of a row in [`StageProduct`]: the products run block by
/// block with a block's accumulators in registers.
const BLOCK: usize = 6;

/// A row block of [`StageProduct`].
type Block = [Lane; BLOCK];

/// Lanes per row of [`StageProduct`]'s scratch for nz = nx + nu columns:
/// whole blocks.
fn product_stride(nz: usize) -> usize {
    nz.div_ceil(4).div_ceil(BLOCK).max(1) * BLOCK
}

/// Block `b` of the row starting at `row` in rows of lanes.
#[inline(always)]
fn block(rows: &[Lane], row: usize, b: usize) -> &Block {
    let start = row + b * BLOCK;
    rows[start..start + BLOCK]
        .try_into()
        .expect("a block is BLOCK lanes")
}

/// acc += Yᵀ W Y for one stage (its lower triangle exact; W column-major
/// nz×nz, the rest in rows of [`product_stride`] lanes), over the structural
/// non-zeros (`ent`, `val`, column starts `ptr`) of Y.
struct StageProduct<'a> {
    nz: usize,
    w: &'a [f64],
    /// The lanes [lo, hi) of W's structural non-zeros, row by row.
    w_lanes: &'a [(usize, usize)],
    /// Scratch: W's rows, U = Yᵀ W row by row, and Uᵀ.
    w_rows: &'a mut [Lane],
    u: &'a mut [Lane],
    ut: &'a mut [Lane],
    acc: &'a mut [Lane],
    ptr: &'a [usize],
    ent: &'a [(usize, usize)],
    val: &'a [f64],
}

impl Kernel for StageProduct<'_> {
    /// W's rows into lanes (W symmetric: its contiguous columns; only the
    /// lanes of its structural non-zeros, the others stay zero); U = Yᵀ W row
    /// by row (row c = Σ_{(r,c)∈Y} y W[r, :]), its transpose by 4×4 blocks,
    /// then column c of acc += y · Uᵀ[r, :] (= (Yᵀ W Y)[:, c]) per non-zero
    /// (r, c) of Y, from the block holding row c on. Every product runs over
    /// a fixed block of lanes held in registers. Per entry of the lower
    /// triangle the operations and their order are those of the dense product
    /// (no fused multiply-adds are emitted), so the values are those of the
    /// plain build.
    #[inline(always)]
    fn body(self) {
        let Self {
            nz,
            w,
            w_lanes,
            w_rows,
            u,
            ut,
            acc,
            ptr,
            ent,
            val,
        } = self;
        let s = product_stride(nz);
        let nb = s / BLOCK;
        for (r, &(lo, hi)) in w_lanes.iter().enumerate() {
            let col = &w[r * nz..(r + 1) * nz];
            let dst = &mut w_rows[r * s..(r + 1) * s];
            for l in lo..hi {
                dst[l] = match col.get(4 * l..4 * l + 4) {
                    Some(&[a, b, c, d]) => [a, b, c, d],
                    _ => std::array::from_fn(|k| col.get(4 * l + k).copied().unwrap_or(0.0)),
                };
            }
        }
        for c in 0..nz {
            let (ent, val) = (&ent[ptr[c]..ptr[c + 1]], &val[ptr[c]..ptr[c + 1]]);
            for b in 0..nb {
                let mut a: Block = [[0.0; 4]; BLOCK];
                if let Some((&(r0, _), &y0)) = ent.first().zip(val.first()) {
                    let x = block(w_rows, r0 * s, b);
                    for l in 0..BLOCK {
                        a[l] = x[l].map(|v| y0 * v);
                    }
                    for (&(r, _), &y) in ent[1..].iter().zip(&val[1..]) {
                        let x = block(w_rows, r * s, b);
                        for l in 0..BLOCK {
                            for k in 0..4 {
                                a[l][k] += y * x[l][k];
                            }
                        }
                    }
                }
                u[c * s + b * BLOCK..c * s + (b + 1) * BLOCK].copy_from_slice(&a);
            }
        }
        // Uᵀ by 4×4 blocks: rows 4i.. of U at lane l are rows 4l.. of Uᵀ at lane i.
        for i in 0..s {
            let rows = &u[4 * i * s..4 * (i + 1) * s];
            for l in 0..s {
                let b = [rows[l], rows[s + l], rows[2 * s + l], rows[3 * s + l]];
                for (k, t) in ut[4 * l * s..4 * (l + 1) * s]
                    .chunks_exact_mut(s)
                    .enumerate()
                {
                    t[i] = [b[0][k], b[1][k], b[2][k], b[3][k]];
                }
            }
        }
        for c in 0..nz {
            let (ent, val) = (&ent[ptr[c]..ptr[c + 1]], &val[ptr[c]..ptr[c + 1]]);
            if ent.is_empty() {
                continue;
            }
            for b in c / (4 * BLOCK)..nb {
                let dst = &mut acc[c * s + b * BLOCK..c * s + (b + 1) * BLOCK];
                let mut a: Block = (*dst).try_into().expect("a block is BLOCK lanes");
                for (&(r, _), &y) in ent.iter().zip(val) {
                    let x = block(ut, r * s, b);
                    for l in 0..BLOCK {
                        for k in 0..4 {
                            a[l][k] += y * x[l][k];
                        }
                    }
                }
                dst.copy_from_slice(&a);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{JacobianPattern, PendulumHessian};

    /// A small deterministic generator of values in [−1, 1).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// The setup's structure for seven joints: x = [q θ q̇ θ̇], u = q̈.
    fn setup_blocks() -> (ArmBlocks, Vec<(usize, usize)>) {
        let (n, nx, nu) = (7, 16, 7);
        let mut dfdx: Vec<(usize, usize)> = (0..=n).map(|i| (i, n + 1 + i)).collect();
        dfdx.extend((0..nx).map(|c| (nx - 1, c)));
        let mut dfdu: Vec<(usize, usize)> = (0..n).map(|j| (n + 1 + j, j)).collect();
        dfdu.extend((0..n).map(|j| (nx - 1, j)));
        let pattern = PendulumHessian::pattern(n);
        let mut curved = vec![false; nx + nu];
        for &(i, j) in &pattern {
            curved[i] = true;
            curved[j] = true;
        }
        let arm = DoubleIntegrator {
            n,
            position: 0,
            velocity: n + 1,
            input: 0,
        };
        let jac = JacobianPattern { dfdx, dfdu };
        let blocks = ArmBlocks::new(arm, nx, nu, &jac, &curved, &pattern)
            .expect("the setup's double integrator fits");
        (blocks, pattern)
    }

    #[test]
    fn octets_equal_the_generic_block_product_on_random_points() {
        let (arm, pattern) = setup_blocks();
        let octet_blocks = arm.octets.expect("the setup's layout fits the octets");
        assert_eq!(arm.others, [7], "θ is the one other curved variable");
        let (nz, ld) = (23, 24);
        let mut rng = Lcg(0x000c_7e75_eed5);
        for point in 0..20 {
            let mut w = vec![0.0; nz * nz];
            for &(i, j) in &pattern {
                if i <= j {
                    let v = rng.next();
                    w[j * nz + i] = v;
                    w[i * nz + j] = v;
                }
            }
            let coef = [rng.next(), rng.next(), rng.next()];
            let mut yo = vec![0.0; ld];
            for y in &mut yo[..nz] {
                *y = rng.next();
            }
            let (mut ho, mut generic) = (vec![0.0; ld], vec![0.0; ld * ld]);
            ArmProduct {
                nz,
                arm: &arm,
                coef,
                w: &w,
                yo: &yo,
                ho: &mut ho,
                acc: &mut generic,
            }
            .body();
            let (mut wo, mut octets) = (vec![[0.0; OCTET]; 9 * OCTET], vec![0.0; ld * ld]);
            Octets {
                coef,
                blocks: octet_blocks,
                w: w.as_slice().try_into().unwrap(),
                w_octets: as_octets(&mut wo),
                theta: yo.as_slice().try_into().ok(),
                acc: octets.as_mut_slice().try_into().unwrap(),
            }
            .body();
            let scale = generic.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
            for c in 0..nz {
                for r in c..nz {
                    let (g, o) = (generic[c * ld + r], octets[c * ld + r]);
                    assert!(
                        (g - o).abs() <= 1e-14 * scale,
                        "point {point}, entry ({r}, {c}): generic {g}, octets {o}"
                    );
                }
            }
        }
    }
}
