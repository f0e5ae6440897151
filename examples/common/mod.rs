//! Helpers shared by the estimation examples (not an example itself).
// Each example uses only some of these.
#![allow(dead_code)]

use beam_handling::kinematics::Chain;
use std::path::{Path, PathBuf};

/// File name of the authors' URDF.
pub const AUTHORS_URDF: &str = "setup_descr_pend_fixed.urdf";

/// The repository's copy of the authors' URDF (the fallback when none is found
/// beside the logs).
pub const REPO_AUTHORS_URDF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/robots/setup_descr_pend_fixed.urdf"
);

/// The repository's copy of the paper's logs (`param_estimation_ICRA/`,
/// `vibration_suppression_ICRA/`).
pub const REPO_DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data");

/// The URDF to use: `explicit` if given, else the authors' URDF in the folder of
/// the first log or its parent (the layout of the published data), else the
/// repository's copy.
pub fn find_urdf(explicit: Option<PathBuf>, first_log: &Path) -> Result<PathBuf, String> {
    if let Some(p) = explicit {
        return Ok(p);
    }
    authors_urdf_near(first_log.parent().unwrap_or(Path::new("")))
}

/// The authors' URDF in `dir` or its parent, else the repository's copy.
pub fn authors_urdf_near(dir: &Path) -> Result<PathBuf, String> {
    [
        dir.join(AUTHORS_URDF),
        dir.join("..").join(AUTHORS_URDF),
        PathBuf::from(REPO_AUTHORS_URDF),
    ]
    .into_iter()
    .find(|p| p.is_file())
    .ok_or_else(|| {
        format!(
            "no {AUTHORS_URDF} in {} or its parent folder, nor in the repository's robots/; pass --urdf PATH",
            dir.display()
        )
    })
}

/// Kinematics from `panda_link0` to the beam frame `pendulum_rod`.
pub fn beam_chain(urdf: &Path) -> Result<Chain, beam_handling::Error> {
    Ok(Chain::from_urdf_file(urdf, "panda_link0", "pendulum_rod")?)
}

/// Print an error's message (not its Debug form) and fail.
pub fn report(result: Result<(), Box<dyn std::error::Error>>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
