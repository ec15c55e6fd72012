//! Shared support for the end-to-end tests in `tests/` and the benches in `benches/`:
//! where the shared real-data archive lives.

use std::path::PathBuf;

/// The shared Bandai-Namco takes (`../shared/data/bandai-namco-1/data` from the workspace).
/// Under CI (`CI=true`) a missing archive is a failure, elsewhere it returns `None`.
pub fn shared_takes_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/bandai-namco-1/data");
    if dir.is_dir() {
        Some(dir)
    } else if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true but the shared data is missing at {}", dir.display());
    } else {
        None
    }
}

/// The shared takes' paths, sorted (the archive's path order).
pub fn shared_takes() -> Option<Vec<PathBuf>> {
    let dir = shared_takes_dir()?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    files.sort();
    Some(files)
}
