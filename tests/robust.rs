//! Robust planning against the beam's natural frequency (scenario copies):
//! the scenario model's derivatives, the robust settings' validation, and the
//! robust plan of T1 on perturbed beams.

use beam_handling::Error;
use beam_handling::evaluation::{
    ShapingSpace, insensitivity, plot_insensitivity, ratio_grid, shape_plan,
};
use beam_handling::execution::{Motion, Plant, SimulationOptions, execute};
use beam_handling::model::{BeamAcceleration, Dynamics, ScenarioSetup, SetupModel};
use beam_handling::ocp::{
    OcpError, OcpSettings, Optimum, PaperTask, PlanModel, Planner, RobustMethod, RobustSettings,
    ScenarioTerminal, SensitivityTerminal,
};
use beam_handling::shaping::{CartesianOptions, ShaperKind};
use nalgebra::DMatrix;
#[path = "common/scratch.rs"]
mod scratch;

#[path = "common/robust.rs"]
mod robust;
use robust::{
    Rng, VARIANTS, assert_within_limits, chain, check_derivatives, invalid, jacobians, pendulum,
    random_point, residual, worst_edge_residual,
};

#[test]
fn one_nominal_copy_equals_the_setup_model_bit_for_bit() {
    let mut rng = Rng(11);
    for variant in VARIANTS {
        let setup = SetupModel::new(chain(), pendulum(variant)).unwrap();
        let scen = ScenarioSetup::new(chain(), pendulum(variant), &[0.0]).unwrap();
        assert_eq!(scen.layout(), setup.layout());
        assert_eq!(scen.jacobian_pattern(), setup.jacobian_pattern());
        let (mut w1, mut w2) = (setup.new_workspace(), scen.new_workspace());
        for _ in 0..5 {
            let (x, u) = random_point(&mut rng, 7, 1);
            let (f1, a1, b1) = jacobians(&setup, &mut w1, &x, &u);
            let (f2, a2, b2) = jacobians(&scen, &mut w2, &x, &u);
            assert_eq!((f1, a1, b1), (f2, a2, b2));
            let (mut e1, mut e2) = (vec![0.0; 16], vec![0.0; 16]);
            setup.eval(&mut w1, &x, &u, &mut e1);
            scen.eval(&mut w2, &x, &u, &mut e2);
            assert_eq!(e1, e2);
            let weights: Vec<f64> = (0..16).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let (mut h1, mut h2) = (DMatrix::zeros(23, 23), DMatrix::zeros(23, 23));
            assert!(setup.hessian_contraction(&mut w1, &x, &u, &weights, &mut h1));
            assert!(scen.hessian_contraction(&mut w2, &x, &u, &weights, &mut h2));
            assert_eq!(h1, h2);
            assert_eq!(
                scen.rest_state(&x[..7]).unwrap(),
                setup.rest_state(&x[..7]).unwrap()
            );
        }
    }
}

#[test]
fn scenario_jacobians_and_hessian_match_central_differences() {
    let mut rng = Rng(5);
    for variant in VARIANTS {
        let m = ScenarioSetup::new(chain(), pendulum(variant), &[-0.1, 0.0, 0.1]).unwrap();
        let nx = m.nx();
        assert_eq!(nx, 20);
        let mut ws = m.new_workspace();
        for _ in 0..4 {
            let (x, u) = random_point(&mut rng, 7, 3);
            let w: Vec<f64> = (0..nx).map(|_| rng.uniform(-2.0, 2.0)).collect();
            check_derivatives(&m, &mut ws, &x, &u, &w);
        }
    }
}

#[test]
fn scenario_model_rejects_bad_offsets() {
    let p = pendulum(BeamAcceleration::Classical);
    assert!(ScenarioSetup::new(chain(), p, &[]).is_err());
    assert!(ScenarioSetup::new(chain(), p, &[0.0, -1.0]).is_err());
    assert!(ScenarioSetup::new(chain(), p, &[f64::NAN]).is_err());
}

#[test]
fn robust_settings_are_validated() {
    for d in [0.0, -0.1, 1.0, 1.5, f64::NAN, f64::INFINITY] {
        let msg = invalid(RobustSettings::band(d));
        assert!(msg.contains("half-width"), "{msg}");
    }
    let scenarios = |copies, terminal| RobustMethod::Scenarios { copies, terminal };
    for copies in [0, 1, 2, 4] {
        let r = RobustSettings::band(0.1).with_method(scenarios(copies, ScenarioTerminal::Hard));
        assert!(invalid(r).contains("odd"));
    }
    for weight in [0.0, -1.0, f64::NAN] {
        let r = RobustSettings::band(0.1)
            .with_method(scenarios(3, ScenarioTerminal::Penalty { weight }));
        assert!(invalid(r).contains("weight"));
    }
    let five = RobustSettings::band(0.1).with_method(scenarios(5, ScenarioTerminal::Hard));
    assert!(Planner::panda(OcpSettings::default().with_robust(Some(five))).is_ok());
    assert_eq!(five.offsets(), vec![-0.1, -0.05, 0.0, 0.05, 0.1]);
    assert_eq!(RobustSettings::default().offsets(), five.offsets());
    let three = RobustSettings::default().with_method(scenarios(
        3,
        ScenarioTerminal::ResidualPenalty { weight: 1e8 },
    ));
    assert_eq!(three.offsets(), vec![-0.1, 0.0, 0.1]);
    // build_robust needs the setting.
    let plain = Planner::panda(OcpSettings::default()).unwrap();
    assert!(matches!(
        plain.build_robust(&PaperTask::T1.task(0.5)),
        Err(Error::Ocp(OcpError::InvalidSettings(_)))
    ));
}

#[test]
fn robust_plan_of_t1_is_insensitive_to_the_beam_frequency() {
    let nominal = Planner::panda(OcpSettings::default()).unwrap();
    // Three copies (−δ, 0, +δ), the scenario method's smallest.
    let three = RobustSettings::default().with_method(RobustMethod::Scenarios {
        copies: 3,
        terminal: ScenarioTerminal::ResidualPenalty { weight: 1e8 },
    });
    let robust = Planner::panda(OcpSettings::default().with_robust(Some(three))).unwrap();
    let aocp = nominal
        .plan(&PaperTask::T1.task(0.44), PlanModel::RigidArm)
        .unwrap();
    let reference = residual(&nominal, &aocp, 1.0);
    let task = PaperTask::T1.task(0.54);
    let ocp = nominal.plan(&task, PlanModel::Beam).unwrap();
    let rob = robust.plan(&task, PlanModel::Beam).unwrap();
    assert_eq!(rob.layout.beams, 3);
    assert_eq!(rob.states.ncols(), 20);
    let worst = |o: &Optimum| worst_edge_residual(&nominal, o);
    let (w_ocp, w_rob) = (worst(&ocp), worst(&rob));
    assert!(
        w_rob < 0.5 * w_ocp,
        "robust worst edge residual {w_rob} rad·s vs nominal OCP's {w_ocp}"
    );
    // On the nominal beam it stays (nearly) at rest.
    let v_nominal = residual(&nominal, &rob, 1.0);
    assert!(
        v_nominal <= 0.01 * reference,
        "robust plan on the nominal beam: {v_nominal} rad·s vs aOCP {reference}"
    );
    // Its 1 kHz execution respects every hardware limit.
    assert_within_limits(&nominal, &rob);
    // The insensitivity curves say the same, and plot.
    let motions = [
        ("aOCP".to_string(), Motion::from_optimum(&aocp)),
        ("OCP".to_string(), Motion::from_optimum(&ocp)),
        ("robust OCP".to_string(), Motion::from_optimum(&rob)),
    ];
    let ratios = ratio_grid(0.8, 1.2, 9).unwrap();
    let options = SimulationOptions::default();
    let curves = insensitivity(&nominal, &motions, &ratios, reference, &options).unwrap();
    assert_eq!(curves.curves.len(), 3);
    assert!((curves.curves[0].percent[4] - 100.0).abs() < 1e-9);
    assert!(curves.worst_percent(2, 0.9, 1.1) < 0.5 * curves.worst_percent(1, 0.9, 1.1));
    assert_eq!(curves.table().lines().count(), ratios.len() + 1);
    let dir = scratch::scratch("robust");
    let svg = dir.path().join("insensitivity.svg");
    plot_insensitivity(&svg, &curves, "T1: residual vs ω_n").unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<svg") && text.contains("robust OCP"));
    std::fs::remove_file(&svg).unwrap();
    assert!(ratio_grid(1.2, 0.8, 9).is_err());
    assert!(insensitivity(&nominal, &motions, &ratios, 0.0, &options).is_err());
}

/// The figures of issue #13: worst residual over ω_n ∈ {0.9, 0.95, 1, 1.05, 1.1}·ω_n
/// (% of the aOCP's on the nominal beam at the shortest t_f) of the nominal
/// OCP, the robust OCP (scenarios and sensitivity, hard and penalty) and the
/// ZVD-shaped aOCP. Slow: run with
/// `cargo test --release --test robust -- --ignored --nocapture`.
#[test]
#[ignore]
fn measure_robustness_table() {
    let tasks: &[(PaperTask, &[f64])] = &[
        (PaperTask::T1, &[0.44, 0.47, 0.50, 0.54, 0.61]),
        (PaperTask::T2, &[0.46, 0.49, 0.52, 0.56, 0.63]),
        (PaperTask::T3, &[0.81, 0.84, 0.87, 0.91, 0.98]),
    ];
    let only: Option<String> = std::env::var("ROBUST_TASK").ok();
    let nominal = Planner::panda(OcpSettings::default()).unwrap();
    let methods: Vec<(String, RobustSettings)> = {
        let m = |copies, terminal| {
            RobustSettings::band(0.1).with_method(RobustMethod::Scenarios { copies, terminal })
        };
        let pen = |weight| ScenarioTerminal::Penalty { weight };
        let res = |weight| ScenarioTerminal::ResidualPenalty { weight };
        let sens = |terminal| {
            RobustSettings::band(0.1).with_method(RobustMethod::Sensitivity { terminal })
        };
        vec![
            ("hard K=3".to_string(), m(3, ScenarioTerminal::Hard)),
            ("pen 1e8 K=3".into(), m(3, pen(1e8))),
            ("res 1e8 K=3".into(), m(3, res(1e8))),
            ("res 1e8 K=5".into(), m(5, res(1e8))),
            ("sens hard".into(), sens(SensitivityTerminal::Hard)),
            (
                "sens 1e8".into(),
                sens(SensitivityTerminal::Penalty { weight: 1e8 }),
            ),
            (
                "sens 1e10".into(),
                sens(SensitivityTerminal::Penalty { weight: 1e10 }),
            ),
        ]
    };
    let factors = [0.9, 0.95, 1.0, 1.05, 1.1];
    let options = SimulationOptions::default();
    for &(task_id, times) in tasks {
        if only.as_deref().is_some_and(|t| t != format!("{task_id:?}")) {
            continue;
        }
        let t_min = times[0];
        // ROBUST_TIMES=0.47,0.50 measures those travel times only.
        let chosen: Vec<f64> = match std::env::var("ROBUST_TIMES") {
            Ok(v) => v.split(',').map(|t| t.trim().parse().unwrap()).collect(),
            Err(_) => times.to_vec(),
        };
        let aocp = nominal
            .plan(&task_id.task(t_min), PlanModel::RigidArm)
            .unwrap();
        let reference = residual(&nominal, &aocp, 1.0);
        let worst = |o: &Optimum| -> String {
            let v: Vec<f64> = factors
                .iter()
                .map(|&f| 100.0 * residual(&nominal, o, f) / reference)
                .collect();
            let (w, at) = v
                .iter()
                .zip(factors)
                .fold((0.0, 0.0), |a, (p, f)| if *p > a.0 { (*p, f) } else { a });
            format!("{w:.2} % (at {at})")
        };
        println!("{task_id:?}: V_ref = {reference:.4e} rad·s");
        for &t in &chosen {
            let task = task_id.task(t);
            let mut row = format!("{task_id:?} t_f = {t:.2} | OCP ");
            match nominal.plan(&task, PlanModel::Beam) {
                Ok(o) => row += &worst(&o),
                Err(e) => row += &format!("fail ({e})"),
            }
            // ROBUST_METHODS="hard K=3,res 1e8 K=3" measures those methods only.
            let wanted = std::env::var("ROBUST_METHODS").ok();
            for (name, r) in methods.iter().filter(|(name, _)| {
                wanted
                    .as_deref()
                    .is_none_or(|w| w.split(',').any(|m| m.trim() == name))
            }) {
                let p = Planner::panda(OcpSettings::default().with_robust(Some(*r))).unwrap();
                let t0 = std::time::Instant::now();
                match p.solve(&task, PlanModel::Beam) {
                    Ok(o) if o.is_converged() => {
                        let ok = execute(
                            &o,
                            &Plant::Setup(nominal.setup_model().unwrap()),
                            &nominal.settings().limits,
                            &options,
                        )
                        .unwrap()
                        .is_within_limits();
                        row += &format!(
                            " | {name} {}{} [{:.1} s, {} it]",
                            worst(&o),
                            if ok { "" } else { " LIMITS" },
                            t0.elapsed().as_secs_f64(),
                            o.stats.iterations
                        )
                    }
                    Ok(o) => row += &format!(" | {name} {:?}", o.stats.status),
                    Err(e) => row += &format!(" | {name} error {e}"),
                }
            }
            println!("{row}");
        }
        // ZVD- and EI-shaped aOCP at the shortest t_f, and the insensitivity curves.
        let exe = execute(
            &aocp,
            &Plant::Setup(nominal.setup_model().unwrap()),
            &nominal.settings().limits,
            &options,
        )
        .unwrap();
        let omega = beam_handling::evaluation::design_frequency(&nominal, &aocp.q0).unwrap();
        let mut motions = vec![("aOCP".to_string(), Motion::from_optimum(&aocp))];
        for kind in [ShaperKind::Zv, ShaperKind::Zvd, ShaperKind::Ei] {
            let space = ShapingSpace::paper_choice(task_id);
            let s = shape_plan(
                &nominal,
                &exe.trajectory,
                kind,
                omega,
                space,
                &CartesianOptions::default(),
            )
            .unwrap();
            motions.push((
                format!(
                    "{kind} ({space}){}",
                    if s.is_feasible() { "" } else { " infeasible" }
                ),
                Motion::from_trajectory(&s.trajectory).unwrap(),
            ));
        }
        let table = insensitivity(&nominal, &motions, &factors, reference, &options).unwrap();
        for (i, c) in table.curves.iter().enumerate() {
            println!(
                "{task_id:?} {} at {:.3} s: worst ±10 % {:.2} %",
                c.label,
                c.duration,
                table.worst_percent(i, 0.9, 1.1)
            );
        }
        let _ = ratio_grid(0.8, 1.2, 41).unwrap();
    }
}

/// A robust method from a compact spec `terminal[weight]:copies:spread:low[:soft]`
/// with terminal `hard`, `pen`, `res` or `mm` (minimax), weight 1e8 unless
/// given, `soft`: the nominal copy ends as the others; e.g. `mm1e6:3:1.1:1:soft`.
fn robust_from_spec(spec: &str) -> RobustSettings {
    let f: Vec<&str> = spec.split(':').collect();
    let name: String = f[0]
        .chars()
        .take_while(|c| c.is_ascii_alphabetic())
        .collect();
    let weight: f64 = f[0][name.len()..].parse().unwrap_or(1e8);
    let terminal = match name.as_str() {
        "hard" => ScenarioTerminal::Hard,
        "pen" => ScenarioTerminal::Penalty { weight },
        "res" => ScenarioTerminal::ResidualPenalty { weight },
        "mm" => ScenarioTerminal::Minimax { weight },
        other => panic!("unknown terminal {other}"),
    };
    RobustSettings::band(0.1)
        .with_method(RobustMethod::Scenarios {
            copies: f[1].parse().unwrap(),
            terminal,
        })
        .with_spread(f[2].parse().unwrap())
        .with_low_side_weight(f[3].parse().unwrap())
        .with_nominal_rest(f.get(4) != Some(&"soft"))
}

/// Placement and terminal variants of the scenario method: worst residual
/// over 21 plant ω_n in [0.9, 1.1] (% of the aOCP's nominal at t_f,min).
/// `ROBUST_SPECS=res:3:1:1,mm:3:1.1:1 ROBUST_TASK=T1 ROBUST_TIMES=0.50,0.54`;
/// run with `cargo test --release --test robust -- --ignored --nocapture measure_placement`.
#[test]
#[ignore]
fn measure_placement() {
    let task_id = match std::env::var("ROBUST_TASK").as_deref() {
        Ok("T2") => PaperTask::T2,
        Ok("T3") => PaperTask::T3,
        _ => PaperTask::T1,
    };
    let t_min = task_id.travel_times()[0];
    let times: Vec<f64> = std::env::var("ROBUST_TIMES")
        .map(|v| v.split(',').map(|t| t.trim().parse().unwrap()).collect())
        .unwrap_or_else(|_| vec![t_min + 0.06]);
    let specs = std::env::var("ROBUST_SPECS").unwrap_or_else(|_| "res:3:1:1".into());
    let nominal = Planner::panda(OcpSettings::default()).unwrap();
    let aocp = nominal
        .plan(&task_id.task(t_min), PlanModel::RigidArm)
        .unwrap();
    let reference = residual(&nominal, &aocp, 1.0);
    let ratios = ratio_grid(0.9, 1.1, 21).unwrap();
    let options = SimulationOptions::default();
    for &t in &times {
        for spec in specs.split(',') {
            let p =
                Planner::panda(OcpSettings::default().with_robust(Some(robust_from_spec(spec))))
                    .unwrap();
            let t0 = std::time::Instant::now();
            let o = p.solve(&task_id.task(t), PlanModel::Beam).unwrap();
            let secs = t0.elapsed().as_secs_f64();
            if !o.is_converged() {
                println!(
                    "{task_id:?} {t:.2} {spec}: {:?} [{secs:.1} s]",
                    o.stats.status
                );
                continue;
            }
            let motions = [(spec.to_string(), Motion::from_optimum(&o))];
            let c = insensitivity(&nominal, &motions, &ratios, reference, &options).unwrap();
            let (w, at) = ratios
                .iter()
                .zip(&c.curves[0].percent)
                .fold((0.0, 0.0), |a, (r, p)| if *p > a.0 { (*p, *r) } else { a });
            let ok = execute(
                &o,
                &Plant::Setup(nominal.setup_model().unwrap()),
                &nominal.settings().limits,
                &options,
            )
            .unwrap()
            .is_within_limits();
            println!(
                "{task_id:?} {t:.2} {spec}: worst {w:.2} % at {at:.2}, nominal {:.3} %{} [{secs:.1} s, {} it]",
                c.curves[0].percent[10],
                if ok { "" } else { " LIMITS" },
                o.stats.iterations
            );
        }
    }
}

#[test]
fn copy_placement_and_side_weights_are_validated_and_applied() {
    let r = RobustSettings::band(0.1)
        .with_method(RobustMethod::Scenarios {
            copies: 5,
            terminal: ScenarioTerminal::Minimax { weight: 1e6 },
        })
        .with_spread(1.2)
        .with_low_side_weight(3.0);
    let o = r.offsets();
    let want = [-0.12, -0.06, 0.0, 0.06, 0.12];
    assert!(
        o.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-15),
        "{o:?}"
    );
    let t = ScenarioTerminal::Minimax { weight: 1e6 };
    // (ω_n/ω_{n,j})⁴ scaling, times the side factor below the nominal ω_n.
    assert_eq!(r.copy_weight(t, 0.1), Some(1e6 / 1.1f64.powi(4)));
    assert_eq!(r.copy_weight(t, -0.1), Some(1e6 / 0.9f64.powi(4) * 3.0));
    assert_eq!(r.copy_weight(ScenarioTerminal::Hard, -0.1), None);
    assert!(Planner::panda(OcpSettings::default().with_robust(Some(r))).is_ok());
    for s in [0.9, 2.5, f64::NAN] {
        assert!(invalid(RobustSettings::band(0.1).with_spread(s)).contains("spread"));
    }
    // spread·δ must stay below 1.
    assert!(invalid(RobustSettings::band(0.6).with_spread(2.0)).contains("spread"));
    for w in [0.0, -1.0, f64::INFINITY] {
        assert!(invalid(RobustSettings::band(0.1).with_low_side_weight(w)).contains("low-side"));
    }
    let m = RobustSettings::band(0.1).with_method(RobustMethod::Scenarios {
        copies: 3,
        terminal: ScenarioTerminal::Minimax { weight: 0.0 },
    });
    assert!(invalid(m).contains("weight"));
}

#[test]
fn minimax_epigraph_and_soft_nominal_shape_the_nlp() {
    let task = PaperTask::T1.task(0.3);
    let mm = |nominal_rest| {
        let r = RobustSettings::band(0.1)
            .with_method(RobustMethod::Scenarios {
                copies: 3,
                terminal: ScenarioTerminal::Minimax { weight: 1e8 },
            })
            .with_nominal_rest(nominal_rest);
        Planner::panda(OcpSettings::default().with_robust(Some(r)))
            .unwrap()
            .build_robust(&task)
            .unwrap()
    };
    use beam_handling::solver::Nlp;
    let (hard_nominal, soft_nominal) = (mm(true), mm(false));
    let l = hard_nominal.layout().clone();
    // τ plus one row per copy in the epigraph: 2 with the nominal copy at rest, 3 without.
    assert_eq!(hard_nominal.num_variables(), l.num_variables() + 1);
    assert_eq!(hard_nominal.num_constraints(), l.num_constraints() + 2);
    assert_eq!(soft_nominal.num_constraints(), l.num_constraints() + 3);
    let n = hard_nominal.num_variables();
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    hard_nominal.variable_bounds(&mut lo, &mut hi);
    assert_eq!((lo[n - 1], hi[n - 1]), (0.0, f64::INFINITY));
    // The nominal copy's θ_N is fixed only with nominal_rest.
    let it = l.x(l.intervals) + l.state.theta_of(1);
    assert_eq!(lo[it], hi[it]);
    soft_nominal.variable_bounds(&mut lo, &mut hi);
    assert!(lo[it] < hi[it]);
    let m = soft_nominal.num_constraints();
    let (mut gl, mut gu) = (vec![0.0; m], vec![0.0; m]);
    soft_nominal.constraint_bounds(&mut gl, &mut gu);
    assert!(gl[m - 3..].iter().all(|v| *v == f64::NEG_INFINITY));
    assert!(gu[m - 3..].iter().all(|v| *v == 0.0));
}
