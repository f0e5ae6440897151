//! The Riccati backend: the stagewise problem description, the KKT solve
//! against a dense reference, and the interior point on toy problems.

use beam_handling::solver::riccati::{
    RiccatiError, StageDerivatives, StageDims, StageMultipliers, StageValues, StagewiseProblem,
    validate,
};
use nalgebra::DMatrix;

/// A cart (p, v) driven by its acceleration a, with a jerk limit carried by
/// state augmentation (w_k = a_{k−1}, w_0 = 0): min Σ a_k² + ρ(a_k − w_k)²
/// (k ≥ 1) to rest at p = target, with |a| ≤ a_max, |a_k − w_k| ≤ da (k ≥ 0)
/// and a terminal equality.
#[derive(Debug, Clone)]
struct Cart {
    n: usize,
    h: f64,
    target: f64,
    a_max: f64,
    da: f64,
    rho: f64,
    /// Coefficient of a cubic cost term ε·p³ (makes the problem non-convex).
    cubic: f64,
    /// Coefficient of a quadratic cost term γ·p² (γ < 0: unbounded).
    quadratic: f64,
    /// A lower == upper bound on u at stage 1 (invalid on purpose).
    fixed_bound: bool,
    /// A control at the terminal stage (invalid on purpose).
    terminal_control: bool,
}

impl Cart {
    fn new(n: usize) -> Self {
        Self {
            n,
            h: 0.1,
            target: 1.0,
            a_max: 10.0,
            da: 10.0,
            rho: 0.1,
            cubic: 0.0,
            quadratic: 0.0,
            fixed_bound: false,
            terminal_control: false,
        }
    }
}

impl StagewiseProblem for Cart {
    fn num_intervals(&self) -> usize {
        self.n
    }
    fn dims(&self, k: usize) -> StageDims {
        let terminal = k == self.n;
        StageDims {
            nx: 3,
            nu: usize::from(!terminal || self.terminal_control),
            ng: usize::from(!terminal),
            ne: if terminal { 2 } else { 0 },
        }
    }
    fn initial_state(&self, x0: &mut [f64]) {
        x0.fill(0.0);
    }
    fn initial_guess(&self, _k: usize, z: &mut [f64]) {
        z.fill(0.0);
    }
    fn bounds(&self, k: usize, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
        if k < self.n {
            lower[3] = -self.a_max;
            upper[3] = self.a_max;
            if k == 1 && self.fixed_bound {
                lower[3] = 0.0;
                upper[3] = 0.0;
            }
        }
    }
    fn ineq_bounds(&self, _k: usize, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(-self.da);
        upper.fill(self.da);
    }
    fn evaluate(&mut self, k: usize, z: &[f64], out: StageValues<'_>) -> bool {
        let (p, v, w) = (z[0], z[1], z[2]);
        *out.cost = self.cubic * p * p * p + self.quadratic * p * p;
        if k == self.n {
            out.eq[0] = p - self.target;
            out.eq[1] = v;
            return true;
        }
        let a = z[3];
        *out.cost += a * a
            + if k >= 1 {
                self.rho * (a - w) * (a - w)
            } else {
                0.0
            };
        out.next[0] = p + self.h * v + 0.5 * self.h * self.h * a;
        out.next[1] = v + self.h * a;
        out.next[2] = a;
        out.ineq[0] = a - w;
        true
    }
    fn derivatives(&mut self, k: usize, z: &[f64], out: StageDerivatives<'_>) -> bool {
        out.grad.fill(0.0);
        out.grad[0] = 3.0 * self.cubic * z[0] * z[0] + 2.0 * self.quadratic * z[0];
        if k == self.n {
            out.eq.fill(0.0);
            out.eq[(0, 0)] = 1.0;
            out.eq[(1, 1)] = 1.0;
            return true;
        }
        let (w, a) = (z[2], z[3]);
        out.grad[3] = 2.0 * a;
        if k >= 1 {
            out.grad[3] += 2.0 * self.rho * (a - w);
            out.grad[2] = -2.0 * self.rho * (a - w);
        }
        out.ineq.fill(0.0);
        out.ineq[(0, 3)] = 1.0;
        out.ineq[(0, 2)] = -1.0;
        let d = &mut *out.dynamics;
        d.fill(0.0);
        d[(0, 0)] = 1.0;
        d[(0, 1)] = self.h;
        d[(0, 3)] = 0.5 * self.h * self.h;
        d[(1, 1)] = 1.0;
        d[(1, 3)] = self.h;
        d[(2, 3)] = 1.0;
        true
    }
    fn hessian(
        &mut self,
        k: usize,
        z: &[f64],
        m: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool {
        hess.fill(0.0);
        hess[(0, 0)] = m.objective * (6.0 * self.cubic * z[0] + 2.0 * self.quadratic);
        if k < self.n {
            hess[(3, 3)] = m.objective * 2.0;
            if k >= 1 {
                let r = 2.0 * m.objective * self.rho;
                hess[(3, 3)] += r;
                hess[(2, 2)] += r;
                hess[(2, 3)] -= r;
                hess[(3, 2)] -= r;
            }
        }
        true
    }
}

#[test]
fn validate_accepts_a_well_formed_problem_and_returns_its_sizes() {
    let dims = validate(&Cart::new(4)).unwrap();
    assert_eq!(dims.len(), 5);
    assert_eq!(dims[0].nz(), 4);
    assert_eq!(dims[4].nu, 0);
    assert_eq!(dims[4].ne, 2);
    assert_eq!(dims[2].ng, 1);
}

#[test]
fn validate_rejects_fixed_bounds_terminal_controls_and_empty_horizons() {
    let mut cart = Cart::new(4);
    cart.fixed_bound = true;
    let e = validate(&cart).unwrap_err();
    assert!(
        matches!(&e, RiccatiError::InvalidProblem(m) if m.contains("equality row")),
        "{e}"
    );
    let mut cart = Cart::new(4);
    cart.terminal_control = true;
    let e = validate(&cart).unwrap_err();
    assert!(
        matches!(&e, RiccatiError::InvalidProblem(m) if m.contains("terminal")),
        "{e}"
    );
    let e = validate(&Cart::new(0)).unwrap_err();
    assert!(
        matches!(&e, RiccatiError::InvalidProblem(m) if m.contains("N = 0")),
        "{e}"
    );
}

// ---------------------------------------------------------------------------
// KKT solve against a dense reference.

use beam_handling::solver::riccati::{KktFailure, KktPoint, KktVectors, RiccatiKkt, StageMatrices};
use nalgebra::DVector;

/// A small deterministic generator (xorshift), uniform in [−1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.next())
    }
    fn vector(&mut self, n: usize) -> DVector<f64> {
        DVector::from_fn(n, |_, _| self.next())
    }
    /// M Mᵀ + shift·I.
    fn spd(&mut self, n: usize, shift: f64) -> DMatrix<f64> {
        let m = self.matrix(n, n);
        &m * m.transpose() + DMatrix::identity(n, n) * shift
    }
}

struct RandomQp {
    dims: Vec<StageDims>,
    m: Vec<StageMatrices>,
    v: KktVectors,
}

/// Stage sizes from (nx, nu, ne) triples (nu = 0 at the last).
fn random_qp(rng: &mut Rng, sizes: &[(usize, usize, usize)]) -> RandomQp {
    let dims: Vec<StageDims> = sizes
        .iter()
        .map(|&(nx, nu, ne)| StageDims { nx, nu, ng: 0, ne })
        .collect();
    let n = dims.len() - 1;
    let m = (0..=n)
        .map(|k| {
            let nxn = if k < n { dims[k + 1].nx } else { 0 };
            StageMatrices {
                hess: rng.spd(dims[k].nz(), 0.1),
                dynamics: rng.matrix(nxn, dims[k].nz()),
                eq: rng.matrix(dims[k].ne, dims[k].nz()),
                eq_reg: DVector::zeros(dims[k].ne),
            }
        })
        .collect();
    let mut v = KktVectors::zeros(&dims);
    v.x0 = rng.vector(dims[0].nx);
    for s in &mut v.stages {
        s.grad = rng.vector(s.grad.len());
        s.dynamics = rng.vector(s.dynamics.len());
        s.eq = rng.vector(s.eq.len());
    }
    RandomQp { dims, m, v }
}

/// The dense KKT matrix [H Jᵀ; J 0] and right-hand side −(h, c) over
/// (z_0..z_N, λ_0..λ_N, μ_0..μ_N), with the rows of J: x̄_0 − x_0,
/// [A B]z_k + b_k − x_{k+1}, [C D]z_k + e_k.
fn dense_kkt(qp: &RandomQp) -> (DMatrix<f64>, DVector<f64>) {
    let d = &qp.dims;
    let n = d.len() - 1;
    let zo: Vec<usize> = d
        .iter()
        .scan(0, |o, s| {
            let r = *o;
            *o += s.nz();
            Some(r)
        })
        .collect();
    let nzt: usize = d.iter().map(|s| s.nz()).sum();
    let lo: Vec<usize> = d
        .iter()
        .scan(nzt, |o, s| {
            let r = *o;
            *o += s.nx;
            Some(r)
        })
        .collect();
    let nlt: usize = d.iter().map(|s| s.nx).sum();
    let mo: Vec<usize> = d
        .iter()
        .scan(nzt + nlt, |o, s| {
            let r = *o;
            *o += s.ne;
            Some(r)
        })
        .collect();
    let dim = nzt + nlt + d.iter().map(|s| s.ne).sum::<usize>();
    let mut k_mat = DMatrix::zeros(dim, dim);
    let mut rhs = DVector::zeros(dim);
    let put = |k_mat: &mut DMatrix<f64>, r: usize, c: usize, v: f64| {
        k_mat[(r, c)] += v;
        k_mat[(c, r)] += v;
    };
    for k in 0..=n {
        let (m, v) = (&qp.m[k], &qp.v.stages[k]);
        for i in 0..d[k].nz() {
            for j in 0..d[k].nz() {
                k_mat[(zo[k] + i, zo[k] + j)] = m.hess[(i, j)];
            }
            rhs[zo[k] + i] = -v.grad[i];
        }
        for r in 0..d[k].ne {
            for c in 0..d[k].nz() {
                put(&mut k_mat, mo[k] + r, zo[k] + c, m.eq[(r, c)]);
            }
            rhs[mo[k] + r] = -v.eq[r];
            k_mat[(mo[k] + r, mo[k] + r)] = -m.eq_reg[r];
        }
        if k < n {
            for r in 0..d[k + 1].nx {
                for c in 0..d[k].nz() {
                    put(&mut k_mat, lo[k + 1] + r, zo[k] + c, m.dynamics[(r, c)]);
                }
                put(&mut k_mat, lo[k + 1] + r, zo[k + 1] + r, -1.0);
                rhs[lo[k + 1] + r] = -v.dynamics[r];
            }
        }
    }
    for r in 0..d[0].nx {
        put(&mut k_mat, lo[0] + r, zo[0] + r, -1.0);
        rhs[lo[0] + r] = -qp.v.x0[r];
    }
    (k_mat, rhs)
}

fn flatten(p: &KktPoint) -> DVector<f64> {
    let all: Vec<f64> =
        p.z.iter()
            .chain(&p.lambda)
            .chain(&p.mu)
            .flat_map(|v| v.iter().copied())
            .collect();
    DVector::from_vec(all)
}

fn riccati_solution(qp: &RandomQp) -> (Result<(), KktFailure>, KktPoint, f64) {
    let mut kkt = RiccatiKkt::new(&qp.dims);
    let mut sol = KktPoint::zeros(&qp.dims);
    let f = kkt.factor(&qp.m, 0.0);
    let res = if f.is_ok() {
        kkt.solve(&qp.m, &qp.v, &mut sol)
    } else {
        f64::NAN
    };
    (f, sol, res)
}

fn assert_matches_dense(qp: &RandomQp) {
    let (f, sol, res) = riccati_solution(qp);
    f.unwrap();
    assert!(res <= 1e-12, "refined residual {res:e}");
    let (k_mat, rhs) = dense_kkt(qp);
    let x = flatten(&sol);
    let rel = (&k_mat * &x - &rhs).amax() / rhs.amax().max(1.0);
    assert!(
        rel <= 1e-9,
        "dense residual of the Riccati solution {rel:e}"
    );
    let reference = k_mat.lu().solve(&rhs).expect("nonsingular KKT");
    let err = (&x - &reference).amax() / reference.amax().max(1.0);
    assert!(err <= 1e-8, "Riccati vs dense LU: {err:e}");
}

#[test]
fn riccati_matches_a_dense_lu_on_random_stagewise_qps() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for case in 0..20 {
        let n = 3 + case % 5;
        let mut sizes: Vec<(usize, usize, usize)> = (0..=n)
            .map(|k| {
                let nx = 3 + (k + case) % 3;
                let nu = if k == n { 0 } else { 2 + (k * 7 + case) % 3 };
                (nx, nu, 0)
            })
            .collect();
        // Initial-stage, mid-horizon and terminal equality rows.
        sizes[0].2 = 1;
        sizes[n / 2].2 = 2;
        sizes[n].2 = (case % 4).min(sizes[n].0);
        let qp = random_qp(&mut rng, &sizes);
        assert_matches_dense(&qp);
    }
}

#[test]
fn riccati_refinement_recovers_small_dual_regularisation_of_stiff_rows() {
    // Rows C z + e = R μ with small R (stiff barrier terms held as rows):
    // the factorisation takes R as 0, the refinement must recover it.
    let mut rng = Rng(0x5eed_1234);
    for case in 0..6 {
        let n = 4 + case % 3;
        let sizes: Vec<(usize, usize, usize)> = (0..=n)
            .map(|k| {
                let nu = if k == n { 0 } else { 3 };
                (4, nu, if k == n { 2 } else { 1 + k % 2 })
            })
            .collect();
        let mut qp = random_qp(&mut rng, &sizes);
        for m in &mut qp.m {
            for i in 0..m.eq_reg.len() {
                m.eq_reg[i] = 10f64.powi(-7 - (i as i32 + case as i32) % 4);
            }
        }
        assert_matches_dense(&qp);
    }
    // R = ∞ removes a row: its multiplier is zero and the rest is the QP
    // without it.
    let mut qp = random_qp(&mut rng, &[(3, 2, 1), (3, 2, 2), (3, 0, 1)]);
    qp.m[1].eq_reg[1] = f64::INFINITY;
    let (f, sol, res) = riccati_solution(&qp);
    f.unwrap();
    assert!(res <= 1e-12, "residual {res:e}");
    assert_eq!(sol.mu[1][1], 0.0);
    let mut reduced = random_qp(&mut rng, &[(3, 2, 1), (3, 2, 1), (3, 0, 1)]);
    reduced.m = qp.m.clone();
    reduced.m[1].eq = qp.m[1].eq.rows(0, 1).into_owned();
    reduced.m[1].eq_reg = DVector::zeros(1);
    reduced.v = qp.v.clone();
    reduced.v.stages[1].eq = qp.v.stages[1].eq.rows(0, 1).into_owned();
    let (f, without, _) = riccati_solution(&reduced);
    f.unwrap();
    for k in 0..3 {
        assert!((&sol.z[k] - &without.z[k]).amax() <= 1e-10);
    }
}

/// A random six-stage QP whose every equality row has dual regularisation
/// `r` (stiff rows held as rows: the factorisation takes R as 0, so the
/// solve needs refinement), and its stage sizes.
fn stiff_qp(rng: &mut Rng, r: f64) -> (RandomQp, Vec<(usize, usize, usize)>) {
    let sizes: Vec<(usize, usize, usize)> = (0..=5)
        .map(|k| (4, if k == 5 { 0 } else { 3 }, if k == 5 { 2 } else { 1 }))
        .collect();
    let mut qp = random_qp(rng, &sizes);
    for m in &mut qp.m {
        m.eq_reg.fill(r);
    }
    (qp, sizes)
}

/// The solution of a QP that factorises, refined to a scaled residual of at
/// most 1e-12, and that residual.
fn refined_solution(qp: &RandomQp) -> (KktPoint, f64) {
    let (f, sol, res) = riccati_solution(qp);
    f.unwrap();
    assert!(res <= 1e-12, "refined residual {res:e}");
    (sol, res)
}

/// The refinement's stop is relative to the system's own sizes, not to 1:
/// scaling the right-hand side by a power of two (exact in floating point)
/// scales every pass exactly, so the scaled solve takes the same passes and
/// returns the scaled solution bit for bit, however small the right-hand
/// side (near the optimum it is tiny). The stiff rows make refinement
/// necessary (the factorisation takes their R as 0).
#[test]
fn riccati_refinement_stop_is_invariant_under_scaling_the_right_hand_side() {
    let mut rng = Rng(0x5ca1_ab1e);
    let (qp, sizes) = stiff_qp(&mut rng, 1e-6);
    let (sol, _) = refined_solution(&qp);
    let scale = 2f64.powi(-60);
    let mut small = random_qp(&mut rng, &sizes);
    small.m = qp.m.clone();
    small.v = qp.v.clone();
    small.v.x0 *= scale;
    for s in &mut small.v.stages {
        s.grad *= scale;
        s.dynamics *= scale;
        s.eq *= scale;
    }
    let (f, tiny, _) = riccati_solution(&small);
    f.unwrap();
    assert_eq!(flatten(&tiny), flatten(&sol) * scale);
}

/// `solve_within` with zero targets is `solve` bit for bit; with loose ones
/// the refinement stops once both targets hold, short of round-off, and the
/// solution is as accurate as they say. The stiff rows make refinement
/// necessary (the factorisation takes their R as 0).
#[test]
fn riccati_refinement_stops_early_only_where_both_loose_targets_hold() {
    let mut rng = Rng(0xbead_5eed);
    let (qp, _) = stiff_qp(&mut rng, 1e-4);
    let (full, full_res) = refined_solution(&qp);
    let mut kkt = RiccatiKkt::new(&qp.dims);
    kkt.factor(&qp.m, 0.0).unwrap();
    let mut same = KktPoint::zeros(&qp.dims);
    let res = kkt.solve_within(&qp.m, &qp.v, &mut same, 0.0, 0.0);
    assert_eq!(res, full_res);
    assert_eq!(flatten(&same), flatten(&full));
    let mut loose = KktPoint::zeros(&qp.dims);
    let res = kkt.solve_within(&qp.m, &qp.v, &mut loose, 1e-5, 1e-5);
    assert!(res <= 1e-5, "loose residual {res:e}");
    assert!(res > full_res, "stopped early: {res:e} vs {full_res:e}");
    let (k_mat, rhs) = dense_kkt(&qp);
    let rel = (&k_mat * &flatten(&loose) - &rhs).amax() / rhs.amax().max(1.0);
    assert!(rel <= 1e-5, "dense residual of the loose solution {rel:e}");
    // A loose backward error alone does not stop it: the residual target
    // of 0 keeps the refinement going to round-off.
    let mut strict = KktPoint::zeros(&qp.dims);
    let res = kkt.solve_within(&qp.m, &qp.v, &mut strict, 1e-5, 0.0);
    assert_eq!(res, full_res);
    assert_eq!(flatten(&strict), flatten(&full));
}

#[test]
fn riccati_accepts_curvature_that_is_negative_only_on_constrained_directions() {
    let mut rng = Rng(42);
    // x_N fully fixed by 3 terminal rows; H_N = −I is harmless there.
    let mut qp = random_qp(&mut rng, &[(3, 2, 0), (3, 2, 0), (3, 2, 0), (3, 0, 3)]);
    qp.m[3].hess = -DMatrix::identity(3, 3);
    qp.m[3].eq = DMatrix::identity(3, 3);
    assert_matches_dense(&qp);
}

#[test]
fn riccati_detects_wrong_inertia_and_regularisation_repairs_it() {
    let mut rng = Rng(7);
    let mut qp = random_qp(&mut rng, &[(3, 2, 0), (3, 2, 0), (3, 2, 0), (3, 0, 1)]);
    // Negative curvature in u_1, which no equality row fixes.
    let (nx, nu) = (3, 2);
    for i in 0..nu {
        qp.m[1].hess[(nx + i, nx + i)] -= 50.0;
    }
    let (f, _, _) = riccati_solution(&qp);
    assert_eq!(f, Err(KktFailure::WrongInertia { stage: 1 }));
    let mut kkt = RiccatiKkt::new(&qp.dims);
    kkt.factor(&qp.m, 100.0).unwrap();
    let mut sol = KktPoint::zeros(&qp.dims);
    assert!(kkt.solve(&qp.m, &qp.v, &mut sol) <= 1e-12);
}

/// `factor_start`, `factor_stage` for k = N…0 and `factor_finish` give
/// `factor`'s factorisation bit for bit (the same solve afterwards), the
/// same wrong-inertia stage, and refuse stages out of order.
#[test]
fn riccati_stagewise_factorisation_equals_the_whole_one_bit_for_bit() {
    let mut rng = Rng(0x5eed);
    let sizes = [(4, 2, 1), (4, 3, 0), (5, 2, 2), (4, 2, 0), (4, 0, 2)];
    let qp = random_qp(&mut rng, &sizes);
    let n = qp.dims.len() - 1;
    let (whole, whole_sol, whole_res) = riccati_solution(&qp);
    whole.unwrap();
    let mut kkt = RiccatiKkt::new(&qp.dims);
    kkt.factor_start(0.0);
    for k in (0..=n).rev() {
        kkt.factor_stage(k, &qp.m[k]).unwrap();
    }
    kkt.factor_finish().unwrap();
    let mut sol = KktPoint::zeros(&qp.dims);
    let res = kkt.solve(&qp.m, &qp.v, &mut sol);
    assert_eq!(res.to_bits(), whole_res.to_bits());
    let bits = |p: &KktPoint| -> Vec<u64> { flatten(p).iter().map(|x| x.to_bits()).collect() };
    assert_eq!(bits(&sol), bits(&whole_sol));

    // Out of order: stage N − 1 first, or finishing early.
    let mut kkt = RiccatiKkt::new(&qp.dims);
    kkt.factor_start(0.0);
    assert!(matches!(
        kkt.factor_stage(n - 1, &qp.m[n - 1]),
        Err(KktFailure::Shape { stage, .. }) if stage == n - 1
    ));
    kkt.factor_start(0.0);
    kkt.factor_stage(n, &qp.m[n]).unwrap();
    assert!(matches!(kkt.factor_finish(), Err(KktFailure::Shape { .. })));

    // Negative curvature at stage 1: the same failure stage by stage, and no
    // finish after it.
    let mut bad = random_qp(&mut Rng(7), &[(3, 2, 0), (3, 2, 0), (3, 2, 0), (3, 0, 1)]);
    for i in 0..2 {
        bad.m[1].hess[(3 + i, 3 + i)] -= 50.0;
    }
    let mut kkt = RiccatiKkt::new(&bad.dims);
    kkt.factor_start(0.0);
    let failed = (0..=3)
        .rev()
        .map(|k| kkt.factor_stage(k, &bad.m[k]))
        .find(|r| r.is_err());
    assert_eq!(failed, Some(Err(KktFailure::WrongInertia { stage: 1 })));
    assert!(kkt.factor_finish().is_err());
}

#[test]
fn riccati_drops_a_duplicated_terminal_row_and_reports_uncontrollable_rows() {
    let mut rng = Rng(11);
    let mut qp = random_qp(&mut rng, &[(3, 2, 0), (3, 2, 0), (3, 2, 0), (3, 0, 2)]);
    let row = qp.m[3].eq.row(0).clone_owned();
    qp.m[3].eq.set_row(1, &row);
    qp.v.stages[3].eq[1] = qp.v.stages[3].eq[0];
    let (f, sol, res) = riccati_solution(&qp);
    f.unwrap();
    assert!(res <= 1e-12, "residual {res:e}");
    let x3 = &sol.z[3];
    assert!((row.dot(&x3.transpose()) + qp.v.stages[3].eq[0]).abs() <= 1e-10);
    // One interval, 2 controls, 3 terminal rows: one row reaches x_0.
    let qp = random_qp(&mut rng, &[(3, 2, 0), (3, 0, 3)]);
    let (f, _, _) = riccati_solution(&qp);
    assert_eq!(f, Err(KktFailure::DependentConstraints { rows: 1 }));
}

// ---------------------------------------------------------------------------
// Interior point against Ipopt on the same stagewise problem.

use beam_handling::solver::ipopt::{IpoptOptions, IpoptSolver};
use beam_handling::solver::riccati::{
    IpmMuStrategy, IpmOptions, IpmSolver, IpmStatus, StagewiseNlp,
};

/// Solve with both backends (the Riccati one with barrier update
/// `mu_strategy`); returns (Riccati solution, Ipopt's x, Ipopt's f).
fn both(
    cart: Cart,
    mu_strategy: IpmMuStrategy,
) -> (beam_handling::solver::riccati::IpmSolution, Vec<f64>, f64) {
    let mut p = cart.clone();
    // Both converged tighter than the default so that their optima agree to
    // 1e-8 relative.
    let tol = 1e-12;
    let mut ipm = IpmSolver::new(
        &p,
        IpmOptions {
            tol,
            mu_strategy,
            ..IpmOptions::default()
        },
    )
    .unwrap();
    let sol = ipm.solve(&mut p).unwrap();
    let mut flat = StagewiseNlp::new(cart).unwrap();
    // Both relax every bound by 1e-8 relative (their defaults).
    let options = IpoptOptions {
        tol,
        ..IpoptOptions::default()
    };
    let reference = IpoptSolver::new(options)
        .unwrap()
        .solve(&mut flat)
        .unwrap()
        .require_success()
        .unwrap();
    (sol, reference.x, reference.objective)
}

fn assert_same_optimum(cart: Cart) -> beam_handling::solver::riccati::IpmSolution {
    assert_same_optimum_with(cart, IpmOptions::default().mu_strategy)
}

fn assert_same_optimum_with(
    cart: Cart,
    mu_strategy: IpmMuStrategy,
) -> beam_handling::solver::riccati::IpmSolution {
    let (sol, x, f) = both(cart, mu_strategy);
    assert_eq!(sol.status, IpmStatus::Solved, "{sol:?}");
    assert!(
        (sol.objective - f).abs() <= 1e-8 * f.abs().max(1.0),
        "f {} vs Ipopt {f}",
        sol.objective
    );
    let flat: Vec<f64> = sol.z.iter().flat_map(|z| z.iter().copied()).collect();
    let dz = flat
        .iter()
        .zip(&x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dz <= 1e-6, "max |z − z_Ipopt| = {dz:e}");
    sol
}

#[test]
fn interior_point_reaches_ipopts_optimum_on_an_unconstrained_lq_problem() {
    assert_same_optimum(Cart::new(20));
}

#[test]
fn interior_point_reaches_ipopts_optimum_with_active_bounds_and_jerk_rows() {
    let mut cart = Cart::new(20);
    cart.target = 0.5;
    cart.a_max = 0.70;
    cart.da = 0.3;
    let sol = assert_same_optimum(cart.clone());
    // Both kinds of inequality are active at the optimum.
    let a_peak = sol.z[..20].iter().map(|z| z[3].abs()).fold(0.0, f64::max);
    let jerk_peak = sol.z[..20]
        .iter()
        .map(|z| (z[3] - z[2]).abs())
        .fold(0.0, f64::max);
    assert!(
        a_peak > cart.a_max - 1e-6,
        "peak acceleration {a_peak} (increment {jerk_peak})"
    );
    assert!(jerk_peak > cart.da - 1e-6, "peak increment {jerk_peak}");
}

#[test]
fn interior_point_corrects_the_inertia_on_a_non_convex_problem() {
    let mut cart = Cart::new(20);
    cart.cubic = -20.0;
    cart.a_max = 3.0;
    // The monotone barrier crosses the region of negative curvature (the
    // adaptive one may pass around it, so it checks the optimum only).
    let sol = assert_same_optimum_with(cart.clone(), IpmMuStrategy::Monotone);
    assert!(sol.regularised_iterations > 0, "{sol:?}");
    assert_same_optimum_with(cart, IpmMuStrategy::Adaptive);
}

#[test]
fn interior_point_reports_an_infeasible_problem() {
    let mut cart = Cart::new(20);
    cart.a_max = 0.1;
    let mut ipm = IpmSolver::new(&cart, IpmOptions::default()).unwrap();
    let sol = ipm.solve(&mut cart).unwrap();
    assert_eq!(sol.status, IpmStatus::Infeasible, "{sol:?}");
    assert!(sol.constraint_violation > 0.1);
}

#[test]
fn interior_point_reports_diverging_iterates_on_an_unbounded_problem() {
    let mut cart = Cart::new(20);
    cart.quadratic = -1000.0;
    cart.a_max = f64::INFINITY;
    cart.da = f64::INFINITY;
    let mut ipm = IpmSolver::new(&cart, IpmOptions::default()).unwrap();
    let sol = ipm.solve(&mut cart).unwrap();
    assert_eq!(sol.status, IpmStatus::Diverging, "{sol:?}");
}

// ---------------------------------------------------------------------------
// Memory and threads.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts the allocations of the current thread (tests run on their own
/// threads, so the counts do not mix).
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only bumps a thread-local count.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocations_of_a_solve(cart: &mut Cart, max_iter: usize) -> (usize, usize) {
    let options = IpmOptions {
        max_iter,
        ..IpmOptions::default()
    };
    let mut ipm = IpmSolver::new(cart, options).unwrap();
    let before = ALLOCATIONS.with(Cell::get);
    let sol = ipm.solve(cart).unwrap();
    let after = ALLOCATIONS.with(Cell::get);
    (after - before, sol.iterations)
}

#[test]
fn interior_point_iterations_do_not_allocate() {
    let mut cart = Cart::new(20);
    cart.a_max = 0.7;
    cart.target = 0.5;
    cart.da = 0.3;
    cart.cubic = -1.0;
    let (few, it_few) = allocations_of_a_solve(&mut cart, 2);
    let (many, it_many) = allocations_of_a_solve(&mut cart, 3000);
    assert!(it_many > it_few + 5, "{it_few} vs {it_many} iterations");
    // Only the returned solution allocates, whatever the iteration count.
    assert_eq!(
        few, many,
        "allocations: {few} after {it_few} iterations, {many} after {it_many}"
    );
}

#[test]
fn interior_point_solves_run_in_parallel_with_identical_results() {
    let mut carts: Vec<Cart> = (0..4)
        .map(|i| {
            let mut c = Cart::new(20 + 5 * i);
            c.a_max = 0.7 + 0.1 * i as f64;
            c.target = 0.5;
            c.da = 0.3;
            c
        })
        .collect();
    let sequential: Vec<_> = carts
        .iter_mut()
        .map(|c| {
            IpmSolver::new(c, IpmOptions::default())
                .unwrap()
                .solve(c)
                .unwrap()
        })
        .collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = carts
            .iter_mut()
            .map(|c| {
                s.spawn(move || {
                    IpmSolver::new(c, IpmOptions::default())
                        .unwrap()
                        .solve(c)
                        .unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (a, b) in sequential.iter().zip(&parallel) {
        assert_eq!(a.status, IpmStatus::Solved);
        assert_eq!(
            a, b,
            "a solve on another thread must give the same iterates"
        );
    }
}

// ---------------------------------------------------------------------------
// The beam OCP in stagewise form.

use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::Nlp;
use beam_handling::solver::ipopt::HessianApproximation;
use beam_handling::solver::riccati::OcpStages;

#[test]
fn stagewise_t1_ocp_reaches_the_transcriptions_optimum_with_both_backends() {
    let planner =
        Planner::panda(OcpSettings::default().with_hessian(HessianApproximation::Exact)).unwrap();
    let task = PaperTask::T1.task(0.44);
    let mut nlp = planner.build_beam(&task).unwrap();
    let mut stages = OcpStages::new(&planner, &task, &nlp).unwrap();
    let dims = validate(&stages).unwrap();
    // The objective and constraints of the two forms agree at the start.
    let n = dims.len() - 1;
    let mut z: Vec<DVector<f64>> = dims.iter().map(|d| DVector::zeros(d.nz())).collect();
    for (k, zk) in z.iter_mut().enumerate() {
        stages.initial_guess(k, zk.as_mut_slice());
    }
    stages.initial_state(&mut z[0].as_mut_slice()[..dims[0].nx]);
    let mut cost_sum = 0.0;
    for k in 0..=n {
        let nxn = if k < n { dims[k + 1].nx } else { 0 };
        let values = stage_values(&mut stages, dims[k], nxn, k, z[k].as_slice());
        cost_sum += values[nxn];
    }
    let mut x = vec![0.0; nlp.num_variables()];
    nlp.initial_point(&mut x);
    let f_nlp = nlp.objective(&x, true).unwrap();
    assert!(
        (cost_sum - f_nlp).abs() <= 1e-12 * f_nlp.abs(),
        "{cost_sum} vs {f_nlp}"
    );

    let reference = planner
        .solve_nlp(
            &task,
            PlanModel::Beam,
            &mut nlp,
            std::time::Instant::now(),
            None,
        )
        .unwrap();
    // Ipopt on the stagewise form (augmented states, equality rows for the
    // fixed components) reaches the transcription's optimum.
    let mut flat = StagewiseNlp::new(stages).unwrap();
    let stagewise = IpoptSolver::new(planner.settings().ipopt.clone())
        .unwrap()
        .solve(&mut flat)
        .unwrap()
        .require_success()
        .unwrap();
    let f = reference.stats.objective;
    assert!(
        (stagewise.objective - f).abs() <= 1e-8 * f.abs(),
        "{} vs {f}",
        stagewise.objective
    );
    let z: Vec<DVector<f64>> = (0..=n)
        .map(|k| {
            let o = flat.offset(k);
            DVector::from_column_slice(&stagewise.x[o..o + dims[k].nz()])
        })
        .collect();
    let mut xs = vec![0.0; nlp.num_variables()];
    flat.problem().to_nlp_variables(&z, &mut xs);
    let dx = xs
        .iter()
        .zip(&reference.solution.x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dx <= 1e-6, "max |x − x_Ipopt| = {dx:e}");

    // The Riccati backend reaches the same optimum.
    let mut stages = flat.into_problem();
    let t = std::time::Instant::now();
    let mut ipm = IpmSolver::new(&stages, IpmOptions::default()).unwrap();
    let sol = ipm.solve(&mut stages).unwrap();
    let t_riccati = t.elapsed().as_secs_f64();
    eprintln!(
        "T1: Ipopt (transcription) {} iterations, {:.4} s; Riccati {} iterations ({} regularised), \
         {t_riccati:.4} s; f {:.12} vs {:.12}",
        reference.stats.iterations,
        reference.stats.timings.solve,
        sol.iterations,
        sol.regularised_iterations,
        sol.objective,
        f
    );
    assert_eq!(sol.status, IpmStatus::Solved);
    assert!(
        (sol.objective - f).abs() <= 1e-8 * f.abs(),
        "{} vs Ipopt {f}",
        sol.objective
    );
    stages.to_nlp_variables(&sol.z, &mut xs);
    let dx = xs
        .iter()
        .zip(&reference.solution.x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dx <= 1e-6, "Riccati: max |x − x_Ipopt| = {dx:e}");
}

/// The T1 plan with the stages handed to the problem at once
/// (`parallel_stages`: OcpStages splits them in chunks with `rayon::join` on
/// a worker of rayon's pool, feature `parallel`) and one stage at a time
/// gives the same solve bit for bit: from the test's thread (the chunks one
/// after another) and from a worker of a pool of three (in parallel).
#[test]
fn stagewise_t1_ocp_in_parallel_chunks_gives_the_stage_by_stage_iterates_bit_for_bit() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let nlp = planner.build_beam(&task).unwrap();
    let solve = |parallel_stages: bool| {
        let mut stages = OcpStages::new(&planner, &task, &nlp).unwrap();
        let options = IpmOptions {
            parallel_stages,
            ..planner.settings().riccati.options.clone()
        };
        let mut ipm = IpmSolver::new(&stages, options).unwrap();
        ipm.solve(&mut stages).unwrap()
    };
    let sequential = solve(false);
    assert_eq!(sequential.status, IpmStatus::Solved);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let nested = pool.install(|| solve(true));
    let bits = |v: &[DVector<f64>]| -> Vec<u64> {
        v.iter()
            .flat_map(|x| x.iter().map(|e| e.to_bits()))
            .collect()
    };
    for (how, parallel) in [("parallel", solve(true)), ("nested", nested)] {
        assert_eq!(sequential.iterations, parallel.iterations, "{how}");
        assert_eq!(sequential.counts, parallel.counts, "{how}");
        assert_eq!(
            sequential.objective.to_bits(),
            parallel.objective.to_bits(),
            "{how}: objective {} vs {}",
            sequential.objective,
            parallel.objective
        );
        let pairs = [
            ("z", &sequential.z, &parallel.z),
            ("lambda", &sequential.lambda, &parallel.lambda),
            ("mu_eq", &sequential.mu_eq, &parallel.mu_eq),
            ("y", &sequential.y, &parallel.y),
            (
                "bound_lower",
                &sequential.bound_lower,
                &parallel.bound_lower,
            ),
            (
                "bound_upper",
                &sequential.bound_upper,
                &parallel.bound_upper,
            ),
        ];
        for (name, a, b) in pairs {
            assert_eq!(bits(a), bits(b), "{how}: {name} differs");
        }
    }
}

#[test]
fn riccati_matches_a_dense_lu_with_small_input_matrices_and_many_terminal_rows() {
    let mut rng = Rng(5);
    let n = 12;
    let mut sizes: Vec<(usize, usize, usize)> = (0..=n)
        .map(|k| (8, if k == n { 0 } else { 3 }, 0))
        .collect();
    sizes[0].2 = 3;
    sizes[n - 1].2 = 3;
    sizes[n].2 = 6;
    let mut qp = random_qp(&mut rng, &sizes);
    for k in 0..n {
        let mut b = qp.m[k].dynamics.columns_mut(8, 3);
        b *= 1e-4;
        // A close to the identity, as a short integration step gives.
        let a = DMatrix::identity(8, 8) + qp.m[k].dynamics.columns(0, 8) * 1e-2;
        qp.m[k].dynamics.columns_mut(0, 8).copy_from(&a);
        qp.m[k].eq.columns_mut(0, 8).fill(0.0);
    }
    // Meeting the terminal rows through small B takes large controls and
    // multipliers, so the residual is measured against ‖K‖‖sol‖ (backward
    // error) and against a dense LU's own.
    let (f, sol, _) = riccati_solution(&qp);
    f.unwrap();
    let (k_mat, rhs) = dense_kkt(&qp);
    let x = flatten(&sol);
    let reference = k_mat.clone().lu().solve(&rhs).unwrap();
    let backward =
        |v: &DVector<f64>| (&k_mat * v - &rhs).amax() / (k_mat.amax() * v.amax() + rhs.amax());
    assert!(
        x.amax() > 1e6,
        "the case is not badly scaled: |sol| = {:e}",
        x.amax()
    );
    assert!(backward(&x) <= 1e-15, "backward error {:e}", backward(&x));
    assert!(
        backward(&x) <= backward(&reference),
        "{:e} vs dense LU {:e}",
        backward(&x),
        backward(&reference)
    );
    assert!((&x - &reference).amax() <= 1e-5 * reference.amax());
}

use beam_handling::model::SetupModel;

/// Stage k's values (F_k, then ℓ_k) from `stages` at z.
fn stage_values(
    stages: &mut OcpStages<SetupModel>,
    d: StageDims,
    nxn: usize,
    k: usize,
    z: &[f64],
) -> Vec<f64> {
    let (mut cost, mut next, mut g, mut c) =
        (0.0, vec![0.0; nxn], vec![0.0; d.ng], vec![0.0; d.ne]);
    let out = StageValues {
        cost: &mut cost,
        next: &mut next,
        ineq: &mut g,
        eq: &mut c,
    };
    assert!(stages.evaluate(k, z, out));
    next.push(cost);
    next
}

/// Stage k's [A B] from `stages` at z.
fn stage_dynamics(
    stages: &mut OcpStages<SetupModel>,
    d: StageDims,
    nxn: usize,
    k: usize,
    z: &[f64],
) -> DMatrix<f64> {
    let (mut grad, mut a) = (vec![0.0; d.nz()], DMatrix::zeros(nxn, d.nz()));
    let (mut jg, mut jc) = (DMatrix::zeros(d.ng, d.nz()), DMatrix::zeros(d.ne, d.nz()));
    let out = StageDerivatives {
        grad: &mut grad,
        dynamics: &mut a,
        ineq: &mut jg,
        eq: &mut jc,
    };
    assert!(stages.derivatives(k, z, out));
    a
}

/// A value pass takes the step's sensitivities along for the derivative
/// pass at the same point; whatever the order of the calls, every value and
/// [A B] equals that of a fresh evaluation bit for bit.
#[test]
fn stagewise_ocp_reuses_a_value_passs_sensitivities_only_at_its_point() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let nlp = planner.build_beam(&task).unwrap();
    let mut a = OcpStages::new(&planner, &task, &nlp).unwrap();
    let mut b = OcpStages::new(&planner, &task, &nlp).unwrap();
    let dims = validate(&a).unwrap();
    let k = 7;
    let (d, nxn) = (dims[k], dims[k + 1].nx);
    let mut z1 = vec![0.0; d.nz()];
    a.initial_guess(k, &mut z1);
    let z2: Vec<f64> = z1
        .iter()
        .enumerate()
        .map(|(i, v)| v + 1e-3 * (i as f64 + 1.0).sin())
        .collect();
    // Fresh references from b: derivatives first (no value pass before).
    let a_z1 = stage_dynamics(&mut b, d, nxn, k, &z1);
    let a_z2 = stage_dynamics(&mut b, d, nxn, k, &z2);
    // Plain values: b's second value pass in a row (the first one was not
    // followed by a derivative pass at its point, so b steps without
    // sensitivities).
    stage_values(&mut b, d, nxn, k, &z1);
    let plain_z2 = stage_values(&mut b, d, nxn, k, &z2);
    // Accepted trial point: the derivative pass reuses the value pass's.
    let v = stage_values(&mut a, d, nxn, k, &z2);
    assert_eq!(v, plain_z2);
    assert_eq!(stage_dynamics(&mut a, d, nxn, k, &z2), a_z2);
    // Rejected trial point (z2), then accepted z1: recomputed at z1.
    stage_values(&mut a, d, nxn, k, &z2);
    stage_values(&mut a, d, nxn, k, &z1);
    assert_eq!(stage_dynamics(&mut a, d, nxn, k, &z1), a_z1);
    assert_eq!(stage_dynamics(&mut a, d, nxn, k, &z2), a_z2);
}
