//! Paths of the test data kept in the repository, shared by every test crate
//! (`#[path = "common/data.rs"] mod data;`). Each helper panics with the missing
//! path, so a broken checkout fails with a message rather than a bare I/O error.
//!
//! * `data/` — the paper's Franka logs (`param_estimation_ICRA/`,
//!   `vibration_suppression_ICRA/`), see `data/README.md`;
//! * `tests/data/` — Pinocchio reference kinematics and CasADi reference optima,
//!   see `tests/data/README.md`;
//! * `robots/` — the URDFs (ours and the authors').

// Each test crate uses only some of these.
#![allow(dead_code)]

use std::path::PathBuf;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// `rel` under the crate root, checked to exist.
fn existing(rel: &str) -> PathBuf {
    let path = PathBuf::from(ROOT).join(rel);
    assert!(
        path.exists(),
        "test data {} is missing; it is part of the repository (restore it with `git checkout -- {rel}`)",
        path.display()
    );
    path
}

/// The folder of the paper's robot logs (`data/`).
pub fn logs_dir() -> PathBuf {
    existing("data")
}

/// A robot log, `rel` relative to `data/` (e.g. `param_estimation_ICRA/….csv.gz`).
pub fn log(rel: &str) -> PathBuf {
    existing(&format!("data/{rel}"))
}

/// A reference file in `tests/data/`.
pub fn reference(name: &str) -> PathBuf {
    existing(&format!("tests/data/{name}"))
}

/// Pinocchio reference kinematics of the authors' URDF.
pub fn pinocchio_kinematics() -> PathBuf {
    reference("panda_beam_kinematics.json")
}

/// The authors' URDF (`robots/setup_descr_pend_fixed.urdf`; beam frame `pendulum_rod`).
pub fn authors_urdf() -> PathBuf {
    existing("robots/setup_descr_pend_fixed.urdf")
}

/// Our Panda URDF with exact π/2 (`robots/panda_beam.urdf`; beam frame `beam`).
pub fn panda_urdf() -> PathBuf {
    existing("robots/panda_beam.urdf")
}
