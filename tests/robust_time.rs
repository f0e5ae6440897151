//! The shortest robust travel time (worst residual over an ω_n band ≤ X %)
//! by bisection, for the robust OCP (three copies) against the ZVD-shaped
//! aOCP, from a narrow bracket to keep the solves few.

use beam_handling::evaluation::{
    BandCriterion, MotionMethod, ShapingSpace, aocp_reference, judge_method, minimum_robust_time,
};
use beam_handling::execution::SimulationOptions;
use beam_handling::ocp::{
    OcpSettings, PaperTask, Planner, RobustMethod, RobustSettings, ScenarioTerminal, TimeGrid,
};
use beam_handling::shaping::ShaperKind;

#[test]
fn robust_ocp_reaches_the_band_bound_sooner_than_zvd() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let h = planner.settings().step;
    let task = PaperTask::T1.task(0.44);
    let reference = aocp_reference(&planner, &task, TimeGrid::new(0.44, h).unwrap()).unwrap();
    let criterion = BandCriterion {
        half_width: 0.1,
        points: 5,
        max_percent: 5.0,
        reference,
    };
    let space = ShapingSpace::paper_choice(PaperTask::T1);
    let search = |method| minimum_robust_time(&planner, &task, method, &criterion, space, 52, 54);
    let three = RobustSettings::default().with_method(RobustMethod::Scenarios {
        copies: 3,
        terminal: ScenarioTerminal::ResidualPenalty { weight: 1e8 },
    });
    let robust = search(MotionMethod::Robust(three)).unwrap();
    let zvd = search(MotionMethod::Shaped(ShaperKind::Zvd)).unwrap();
    for m in [&robust, &zvd] {
        // N passes, and was tried; N − 1 was tried and failed.
        assert!(m.result.passes(&criterion), "{}", m.method);
        assert!(m.result.worst_percent <= 5.0);
        assert!(m.evaluations.contains(&(m.intervals, true)));
        assert!(m.evaluations.contains(&(m.intervals - 1, false)));
        let below = m.below.as_ref().expect("N − 1 was judged");
        assert!(!below.passes(&criterion));
        assert_eq!(below.planned.intervals, m.intervals - 1);
    }
    // The robust OCP's t_f is a grid time; the shaped motion is the aOCP's plus the shaper's.
    assert!((robust.travel_time - robust.intervals as f64 * h).abs() < 1e-9);
    assert!(zvd.travel_time > zvd.intervals as f64 * h + 0.2);
    assert!(
        robust.travel_time < zvd.travel_time,
        "robust {} s vs ZVD {} s",
        robust.travel_time,
        zvd.travel_time
    );
    // judge_method agrees with the search at the found N.
    let again = judge_method(
        &planner,
        &task,
        robust.method,
        TimeGrid::from_intervals(robust.intervals, h).unwrap(),
        space,
        &criterion,
        &SimulationOptions::default(),
    )
    .unwrap();
    assert_eq!(again.worst_percent, robust.result.worst_percent);
}

#[test]
fn bad_criteria_and_brackets_are_refused() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let good = BandCriterion {
        half_width: 0.1,
        points: 5,
        max_percent: 5.0,
        reference: 1.0,
    };
    let space = ShapingSpace::Joint;
    for bad in [
        BandCriterion {
            half_width: 0.0,
            ..good
        },
        BandCriterion {
            half_width: 1.0,
            ..good
        },
        BandCriterion {
            max_percent: f64::NAN,
            ..good
        },
        BandCriterion { points: 1, ..good },
    ] {
        assert!(bad.ratios().is_err());
        assert!(
            minimum_robust_time(&planner, &task, MotionMethod::Ocp, &bad, space, 40, 50).is_err()
        );
    }
    assert_eq!(good.ratios().unwrap().len(), 5);
    for (lo, hi) in [(2, 50), (50, 50), (60, 50)] {
        assert!(
            minimum_robust_time(&planner, &task, MotionMethod::Ocp, &good, space, lo, hi).is_err()
        );
    }
    let r = RobustSettings::default();
    assert_eq!(
        MotionMethod::parse("ZVD", r).unwrap(),
        MotionMethod::Shaped(ShaperKind::Zvd)
    );
    assert_eq!(
        MotionMethod::parse(" ei ", r).unwrap(),
        MotionMethod::Shaped(ShaperKind::Ei)
    );
    assert_eq!(
        MotionMethod::parse("robust", r).unwrap(),
        MotionMethod::Robust(r)
    );
    assert_eq!(MotionMethod::parse("Ocp", r).unwrap(), MotionMethod::Ocp);
    assert!(MotionMethod::parse("zvx", r).is_err());
}
