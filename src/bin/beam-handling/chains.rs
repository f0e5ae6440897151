//! Where the kinematic chains come from: the bundled Panda + beam URDF, a
//! user's URDF, or the authors' URDF beside the published logs.

use crate::error::CliResult;
use beam_handling::kinematics::Chain;
use std::path::Path;

/// `robots/panda_beam.urdf`, built in so that the program runs from any folder.
const PANDA_BEAM_URDF: &str = include_str!("../../../robots/panda_beam.urdf");

/// File name of the authors' URDF in the published data folder.
const AUTHORS_URDF: &str = "setup_descr_pend_fixed.urdf";

/// `robots/setup_descr_pend_fixed.urdf`, the authors' URDF that goes with the
/// logs, built in as the fallback when none lies beside them.
const AUTHORS_URDF_TEXT: &str = include_str!("../../../robots/setup_descr_pend_fixed.urdf");

/// The chain from `base` to `frame` of `urdf`, or of the bundled Panda + beam
/// URDF if `urdf` is `None`.
pub fn chain(urdf: Option<&Path>, base: &str, frame: &str) -> CliResult<Chain> {
    Ok(match urdf {
        Some(path) => Chain::from_urdf_file(path, base, frame)?,
        None => Chain::from_urdf_str(PANDA_BEAM_URDF, base, frame)?,
    })
}

/// Kinematics from `panda_link0` to the beam frame `pendulum_rod` of the
/// authors' URDF: `explicit` if given, else the one near the first log (see
/// [`authors_chain_near`]).
pub fn log_chain(explicit: Option<&Path>, first_log: &Path) -> CliResult<Chain> {
    match explicit {
        Some(urdf) => authors_chain(urdf),
        None => authors_chain_near(first_log.parent().unwrap_or(Path::new(""))),
    }
}

/// The authors' URDF in `dir` or its parent (the layout of the published
/// data), else the built-in copy.
pub fn authors_chain_near(dir: &Path) -> CliResult<Chain> {
    match [dir.join(AUTHORS_URDF), dir.join("..").join(AUTHORS_URDF)]
        .into_iter()
        .find(|p| p.is_file())
    {
        Some(urdf) => authors_chain(&urdf),
        None => Ok(Chain::from_urdf_str(
            AUTHORS_URDF_TEXT,
            "panda_link0",
            "pendulum_rod",
        )?),
    }
}

/// Kinematics from `panda_link0` to `pendulum_rod` of the authors' URDF at `urdf`.
pub fn authors_chain(urdf: &Path) -> CliResult<Chain> {
    Ok(Chain::from_urdf_file(urdf, "panda_link0", "pendulum_rod")?)
}
