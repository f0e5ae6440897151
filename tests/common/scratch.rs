//! Scratch folders for tests that write files (`#[path = "common/scratch.rs"]
//! mod scratch;`). They live under Cargo's `CARGO_TARGET_TMPDIR` (inside
//! `target/`, so `cargo clean` removes whatever an aborted run left), never in
//! the system's temporary folder.

// Each test crate uses only some of these.
#![allow(dead_code)]

use std::path::PathBuf;

/// A fresh empty folder, removed when the returned guard drops (also when the
/// test fails, as the guard drops during unwinding).
pub fn scratch(prefix: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(prefix)
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .expect("create a scratch folder under CARGO_TARGET_TMPDIR")
}

/// One fixed folder per test crate, `CARGO_TARGET_TMPDIR/<name>`, for crates
/// whose many cases each write a file of a distinct name: reused (not
/// accumulated) from run to run.
pub fn shared(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).expect("create the test crate's scratch folder");
    dir
}
