//! Soak: many consecutive plans in one process (OCP and aOCP on T1,
//! alternating), reporting the growth of the resident set (RSS, from
//! /proc/self/statm) between the end of a warm-up and the last plan. A
//! steady state means no leak per solve (Ipopt problem, callbacks'
//! workspaces, solutions). Target: ≤ 5 MB growth over 500 plans.
//!
//! `cargo bench --bench soak` (release); `SOAK_PLANS=n` changes the count,
//! `SOAK_SOLVER=riccati` plans with the Riccati backend (without fallback).
//! Exits with status 1 if the growth exceeds the target.

use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner, SolverBackend};
use std::time::Instant;

/// Allowed RSS growth after the warm-up, bytes.
const TARGET_GROWTH: f64 = 5.0 * 1024.0 * 1024.0;
/// Plans before the baseline is taken (allocator pools, lazy statics, Ipopt's
/// first-use tables).
const WARM_UP: usize = 20;

/// Resident set size, bytes (Linux: second field of /proc/self/statm, in pages).
fn rss_bytes() -> f64 {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("/proc/self/statm (Linux)");
    let pages: f64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("statm's resident field");
    // The page size of every Linux target this crate runs on.
    pages * 4096.0
}

fn main() {
    let plans: usize = std::env::var("SOAK_PLANS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(500);
    let settings = match std::env::var("SOAK_SOLVER").as_deref() {
        Ok("riccati") => OcpSettings::default()
            .with_solver(SolverBackend::Riccati)
            .with_fallback(false),
        Ok("ipopt") | Err(_) => OcpSettings::default(),
        Ok(other) => panic!("SOAK_SOLVER={other}: use ipopt or riccati"),
    };
    let solver = settings.solver;
    let planner = Planner::panda(settings).expect("default settings");
    let task = PaperTask::T1.task(0.44);
    let mb = |b: f64| b / (1024.0 * 1024.0);
    let start = Instant::now();
    let (mut baseline, mut peak) = (rss_bytes(), 0.0_f64);
    let mut objective = [f64::NAN; 2];
    for i in 0..plans {
        let model = if i.is_multiple_of(2) {
            PlanModel::Beam
        } else {
            PlanModel::RigidArm
        };
        let optimum = planner.plan(&task, model).expect("T1 at 0.44 s plans");
        assert_eq!(optimum.stats.backend, solver, "plan {i}: another backend");
        // Every plan of the same NLP must land on the same optimum.
        let o = &mut objective[i % 2];
        if o.is_nan() {
            *o = optimum.stats.objective;
        }
        assert_eq!(
            o.to_bits(),
            optimum.stats.objective.to_bits(),
            "plan {i} differs"
        );
        drop(optimum);
        let rss = rss_bytes();
        if i + 1 == WARM_UP.min(plans) {
            baseline = rss;
        }
        peak = peak.max(rss);
        if (i + 1) % 100 == 0 {
            println!(
                "{:4} plans, {:6.1} s, RSS {:7.2} MB",
                i + 1,
                start.elapsed().as_secs_f64(),
                mb(rss)
            );
        }
    }
    let end = rss_bytes();
    let growth = end - baseline;
    println!(
        "soak: {plans} plans (OCP/aOCP alternating, T1 0.44 s, {solver}) in {:.1} s; RSS after {WARM_UP} \
         plans {:.2} MB, at the end {:.2} MB, peak {:.2} MB: growth {:+.2} MB (target ≤ {:.0} MB)",
        start.elapsed().as_secs_f64(),
        mb(baseline),
        mb(end),
        mb(peak),
        mb(growth),
        mb(TARGET_GROWTH)
    );
    if growth > TARGET_GROWTH {
        eprintln!("soak: RSS grew by more than the target");
        std::process::exit(1);
    }
}
