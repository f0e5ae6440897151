//! Repeatable per-callback costs for `valgrind --tool=callgrind` (instruction
//! counts do not depend on the machine's load, unlike criterion's times):
//! `callback_costs WHAT REPS` with WHAT one of `rk4` (one RK4 step with
//! sensitivities of the setup model, h = 0.01 s, M = 2), `jac` (the T1 NLP's
//! Jacobian), `hess` (one forward pass, then REPS Hessians at the same x) or
//! `plan` (the whole T1 plan, Ipopt included), `execute` (the plan then its
//! 1 kHz execution and limit check, as `benches/solve.rs`), `execution-only` (one
//! plan, then REPS executions of its optimum on the setup plant: trajectory,
//! limit check, simulation and residual vibration, as `benches/execution.rs`;
//! a run with 0 is the plan alone), `riccati` (the T1 plan at t_f = 0.44 s with
//! the Riccati backend: build the transcription, its stagewise form and the
//! interior point, solve; `riccati T3` the T3 plan at t_f = 0.81 s; it prints the
//! status, iterations, callback counts per kind, the time split of
//! `IpmSolution::timings` and the wall times of the three steps before the
//! solve; `riccati T1 par` on a worker of rayon's pool with the stages in
//! parallel chunks, as the planner solves, `riccati T1 seq` on this thread one
//! stage at a time) or `all`
//! (Jacobian then Hessian, REPS times).
//! Run it with REPS and with 0: the difference over REPS is the cost of one call.
//!
//! `cargo build --release --example callback_costs && valgrind --tool=callgrind
//! target/release/examples/callback_costs hess 20`
use beam_handling::execution::{Plant, SimulationOptions, execute};
use beam_handling::integrator::Rk4;
use beam_handling::kinematics::Chain;
use beam_handling::model::{BeamAcceleration, BeamParams, Pendulum, SetupModel};
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::Nlp;
use nalgebra::DMatrix;
use std::hint::black_box;
fn main() {
    let what = std::env::args().nth(1).unwrap_or("all".into());
    let reps: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(100);
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    if what == "rk4" {
        let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/panda_beam.urdf");
        let chain = Chain::from_urdf_file(urdf, "panda_link0", "beam").unwrap();
        let m = SetupModel::new(
            chain,
            Pendulum::new(BeamParams::estimated(), BeamAcceleration::Classical).unwrap(),
        )
        .unwrap();
        let x = [
            -1.2, -0.4, 0.3, -2.0, 0.5, 1.4, 0.8, -0.07, 0.4, -0.3, 0.2, 0.5, -0.6, 0.7, -0.2, 0.3,
        ];
        let u = [3.0, -2.0, 4.0, 1.0, -5.0, 6.0, 2.0];
        let rk = Rk4::new(0.01, 2).unwrap();
        let mut ws = rk.workspace(&m);
        let mut f = vec![0.0; 16];
        let (mut a, mut b) = (DMatrix::zeros(16, 16), DMatrix::zeros(16, 7));
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            rk.step_with_sensitivities(&m, &mut ws, black_box(&x), &u, &mut f, &mut a, &mut b);
        }
        println!(
            "rk4 {:.2} us  {}",
            t0.elapsed().as_secs_f64() * 1e6 / reps as f64,
            a[(15, 3)]
        );
        return;
    }
    if what == "execute" {
        let sim = SimulationOptions::default();
        for _ in 0..reps {
            let p =
                beam_handling::execution::plan_and_execute(&planner, &task, PlanModel::Beam, &sim)
                    .unwrap();
            println!("execute it {}", p.0.stats.iterations);
        }
        return;
    }
    if what == "execution-only" {
        let optimum = planner.plan(&task, PlanModel::Beam).unwrap();
        let plant = Plant::Setup(planner.setup_model().unwrap());
        let (limits, sim) = (&planner.settings().limits, SimulationOptions::default());
        let t0 = std::time::Instant::now();
        let mut residual = 0.0;
        for _ in 0..reps {
            let e = execute(black_box(&optimum), &plant, limits, &sim).unwrap();
            residual = e.residual.integral_abs;
        }
        println!(
            "execution-only {:.3} ms residual {residual:.15e}",
            t0.elapsed().as_secs_f64() * 1e3 / reps.max(1) as f64
        );
        return;
    }
    if what == "riccati" {
        riccati(&planner, reps);
        return;
    }
    if what == "plan" {
        let t0 = std::time::Instant::now();
        let mut it = 0;
        let mut obj = 0.0;
        for _ in 0..reps {
            let o = planner.solve(&task, PlanModel::Beam).unwrap();
            it = o.stats.iterations;
            obj = o.solution.objective;
        }
        println!(
            "plan {:.2} ms it {} obj {:.15e}",
            t0.elapsed().as_secs_f64() * 1e3 / reps as f64,
            it,
            obj
        );
        return;
    }
    let mut nlp = planner.build_beam(&task).unwrap();
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut x = vec![0.0; n];
    nlp.initial_point(&mut x);
    let mut jac = vec![0.0; nlp.jacobian_nnz()];
    let mut hess = vec![0.0; nlp.hessian_nnz()];
    let lambda = vec![0.1; m];
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        if what == "jac" || what == "all" {
            nlp.jacobian_values(black_box(&x), true, &mut jac);
        }
        if what == "hess" {
            nlp.hessian_values(black_box(&x), false, 1.0, &lambda, true, &mut hess);
        }
        if what == "all" {
            nlp.hessian_values(black_box(&x), false, 1.0, &lambda, true, &mut hess);
        }
    }
    println!(
        "{what} {:.2} us {} {}",
        t0.elapsed().as_secs_f64() * 1e6 / reps as f64,
        jac.iter().sum::<f64>(),
        hess.iter().sum::<f64>()
    );
}

/// REPS Riccati plans of the task named by the third argument (T1 or T3).
fn riccati(planner: &Planner, reps: usize) {
    use beam_handling::solver::riccati::{IpmSolver, OcpStages};
    let which = std::env::args().nth(3).unwrap_or("T1".into());
    // A fourth argument `par` or `seq`: the solves on a worker of rayon's pool
    // with the stages in parallel chunks, as the planner runs them, or on this
    // thread one stage at a time (without: the planner's setting).
    let parallel_stages = match std::env::args().nth(4).as_deref() {
        Some("par") => true,
        Some("seq") => false,
        _ => planner.settings().parallel_stages,
    };
    let task = match which.as_str() {
        "T3" => PaperTask::T3.task(0.81),
        _ => PaperTask::T1.task(0.44),
    };
    let solves = || {
        for _ in 0..reps {
            let t0 = std::time::Instant::now();
            let nlp = planner.build_beam(&task).unwrap();
            let t1 = std::time::Instant::now();
            let mut stages = OcpStages::new(planner, &task, &nlp).unwrap();
            let t2 = std::time::Instant::now();
            let options = beam_handling::solver::riccati::IpmOptions {
                parallel_stages,
                ..planner.settings().riccati.options.clone()
            };
            let mut ipm = IpmSolver::new(&stages, options).unwrap();
            let t3 = std::time::Instant::now();
            let sol = ipm.solve(&mut stages).unwrap();
            let t = &sol.timings;
            let ms = |a: std::time::Instant, b: std::time::Instant| (b - a).as_secs_f64() * 1e3;
            println!(
                "riccati {which} {} {:?} it {} obj {:.15e} {:?} total {:.2} ms: evaluation {:.2} kkt {:.2} line search {:.2}; before it: build {:.2} stages {:.2} solver {:.2} ms",
                if parallel_stages { "par" } else { "seq" },
                sol.status,
                sol.iterations,
                sol.objective,
                sol.counts,
                t.total * 1e3,
                t.evaluation * 1e3,
                t.kkt * 1e3,
                t.line_search * 1e3,
                ms(t0, t1),
                ms(t1, t2),
                ms(t2, t3),
            );
        }
    };
    if parallel_stages {
        rayon::scope(|_| solves());
    } else {
        solves();
    }
}
