//! The Riccati backend's multipliers, mapped to the transcription's rows and
//! variables with Ipopt's signs: they satisfy the NLP's stationarity
//! ∇f + Jᵀλ − z_L + z_U = 0 at the optimum, equal Ipopt's own multipliers of
//! the same NLP, and an Ipopt warm start from them is a primal-dual one.

use beam_handling::ocp::{OcpSettings, Optimum, PaperTask, PlanModel, Planner, SolverBackend};
use beam_handling::solver::Nlp;
use beam_handling::solver::ipopt::Solution;

/// Both backends on the NLP with its bounds as given (no bound relaxation,
/// which both apply by default), so that both have the same optimum and
/// multipliers, and the returned x (which either backend would project back
/// into the bounds) is the point the multipliers make stationary.
fn exact_bounds(solver: SolverBackend) -> OcpSettings {
    let mut settings = OcpSettings::default().with_solver(solver);
    settings.ipopt.set_num("bound_relax_factor", 0.0);
    settings.riccati.options.bound_relax_factor = 0.0;
    settings.riccati.fallback = false;
    settings
}

/// |∇f + Jᵀλ − z_L + z_U| per variable at the solution, and max |∇f|.
fn stationarity(nlp: &mut impl Nlp, s: &Solution) -> (Vec<f64>, f64) {
    let (n, m, nnz) = (
        nlp.num_variables(),
        nlp.num_constraints(),
        nlp.jacobian_nnz(),
    );
    assert_eq!(s.constraint_multipliers.len(), m);
    assert_eq!(s.lower_bound_multipliers.len(), n);
    let mut grad = vec![0.0; n];
    assert!(nlp.gradient(&s.x, true, &mut grad));
    let (mut rows, mut cols, mut vals) = (vec![0; nnz], vec![0; nnz], vec![0.0; nnz]);
    nlp.jacobian_structure(&mut rows, &mut cols);
    assert!(nlp.jacobian_values(&s.x, false, &mut vals));
    let mut r: Vec<f64> = (0..n)
        .map(|j| grad[j] - s.lower_bound_multipliers[j] + s.upper_bound_multipliers[j])
        .collect();
    for ((&i, &j), v) in rows.iter().zip(&cols).zip(&vals) {
        r[j] += v * s.constraint_multipliers[i];
    }
    (r, max_abs(&grad))
}

fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0f64, |a, b| a.max(b.abs()))
}

fn max_gap(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

fn plan(settings: OcpSettings, task: &beam_handling::ocp::Task) -> (Planner, Optimum) {
    plan_model(settings, task, PlanModel::Beam)
}

fn plan_model(
    settings: OcpSettings,
    task: &beam_handling::ocp::Task,
    model: PlanModel,
) -> (Planner, Optimum) {
    let planner = Planner::panda(settings).unwrap();
    let optimum = planner.plan(task, model).unwrap();
    assert!(optimum.is_converged(), "{:?}", optimum.stats.status);
    (planner, optimum)
}

#[test]
fn riccati_multipliers_make_the_nlp_stationary_and_equal_ipopts() {
    let task = PaperTask::T1.task(0.44);
    let (rp, riccati) = plan(exact_bounds(SolverBackend::Riccati), &task);
    assert_eq!(riccati.stats.backend, SolverBackend::Riccati);
    let (ip, ipopt) = plan(exact_bounds(SolverBackend::Ipopt), &task);
    // Ipopt reports no multipliers for the variables it fixes (x_0, the
    // controls and terminal states fixed by equal bounds), so its
    // stationarity and the comparison hold on the free ones; the Riccati
    // backend's hold on all.
    let nlp = rp.build_beam(&task).unwrap();
    let n = nlp.num_variables();
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    nlp.variable_bounds(&mut lo, &mut hi);
    let free: Vec<usize> = (0..n).filter(|&j| lo[j] < hi[j]).collect();
    assert!(free.len() < n && !free.is_empty());
    let (r, g) = stationarity(&mut rp.build_beam(&task).unwrap(), &riccati.solution);
    let r = max_abs(&r);
    assert!(g > 1.0, "a trivial gradient ({g}) would test nothing");
    assert!(
        r <= 1e-10 * g,
        "Riccati: max |∇L| = {r:e} (max |∇f| = {g:e})"
    );
    // Ipopt's own multipliers meet the same test: the check itself is sound.
    let (ri, _) = stationarity(&mut ip.build_beam(&task).unwrap(), &ipopt.solution);
    let ri = max_abs(free.iter().map(|&j| &ri[j]));
    assert!(ri <= 1e-8 * g, "Ipopt: max |∇L| = {ri:e}");
    let (a, b) = (&riccati.solution, &ipopt.solution);
    let scale = max_abs(&b.constraint_multipliers);
    let dl = max_gap(&a.constraint_multipliers, &b.constraint_multipliers);
    assert!(
        dl <= 1e-9 * scale,
        "max |λ − λ_Ipopt| = {dl:e} of {scale:e}"
    );
    let pick = |v: &[f64]| free.iter().map(|&j| v[j]).collect::<Vec<_>>();
    let bound_scale = pick(&b.lower_bound_multipliers)
        .iter()
        .chain(&pick(&b.upper_bound_multipliers))
        .fold(1.0f64, |m, v| m.max(v.abs()));
    for (x, y) in [
        (&a.lower_bound_multipliers, &b.lower_bound_multipliers),
        (&a.upper_bound_multipliers, &b.upper_bound_multipliers),
    ] {
        let dz = max_gap(&pick(x), &pick(y));
        assert!(
            dz <= 1e-7 * bound_scale,
            "max |z − z_Ipopt| = {dz:e} of {bound_scale:e}"
        );
    }
}

#[test]
fn riccati_multipliers_of_the_rigid_plan_make_its_nlp_stationary() {
    let task = PaperTask::T2.task(0.46);
    let settings = exact_bounds(SolverBackend::Riccati);
    let (p, rigid) = plan_model(settings, &task, PlanModel::RigidArm);
    assert_eq!(rigid.stats.backend, SolverBackend::Riccati);
    let (r, g) = stationarity(&mut p.build_rigid(&task).unwrap(), &rigid.solution);
    let r = max_abs(&r);
    assert!(g > 1.0, "a trivial gradient ({g}) would test nothing");
    assert!(r <= 1e-10 * g, "max |∇L| = {r:e} (max |∇f| = {g:e})");
}

#[test]
fn an_ipopt_warm_start_from_a_riccati_plan_takes_its_multipliers() {
    let task = PaperTask::T1.task(0.50);
    let (_, riccati) = plan(exact_bounds(SolverBackend::Riccati), &task);
    let warm = riccati.solution.warm_start();
    assert!(warm.constraint_multipliers.iter().any(|&l| l != 0.0));
    let ipopt = Planner::panda(exact_bounds(SolverBackend::Ipopt)).unwrap();
    let resolve = |from: &Solution| {
        let mut nlp = ipopt.build_beam(&task).unwrap();
        let again = ipopt.resolve_beam_warm(&task, &mut nlp, from).unwrap();
        assert!(again.is_converged(), "{:?}", again.stats.status);
        let (f, g) = (again.stats.objective, riccati.stats.objective);
        assert!((f - g).abs() <= 1e-8 * g.abs(), "objective {f} vs {g}");
        again.stats.iterations
    };
    let primal_dual = resolve(&riccati.solution);
    let mut primal = riccati.solution.clone();
    for v in [
        &mut primal.constraint_multipliers,
        &mut primal.lower_bound_multipliers,
        &mut primal.upper_bound_multipliers,
    ] {
        v.fill(0.0);
    }
    let primal_only = resolve(&primal);
    println!("Ipopt from the Riccati optimum: {primal_dual} iterations (x alone: {primal_only})");
}
