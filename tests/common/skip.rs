//! Skips that say why, and that fail where a skip would hide a failure (issue 23). Under CI
//! (`CI` set to 1, true or yes, any case, as CI services set it) a missing GPU adapter fails;
//! a missing third-party asset fails where `PENUMBRA_REQUIRE_ASSETS` (1, true or yes) says the
//! machine has them (`.ci/run` sets it when the assets folder exists), since a user's clone has
//! none. An asset that is there but does not load always fails.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

fn truthy(var: &str) -> bool {
    std::env::var(var).is_ok_and(|v| matches!(v.trim().to_ascii_lowercase().as_str(), "1" | "true" | "yes"))
}

/// `CI` is 1, true or yes.
pub fn under_ci() -> bool {
    truthy("CI")
}

/// No GPU adapter for `what`: fails under CI, else prints why it is skipped.
pub fn no_gpu(what: &str, e: impl std::fmt::Display) {
    assert!(!under_ci(), "{what}: no GPU adapter under CI (CI={:?}): {e}", std::env::var("CI").unwrap_or_default());
    eprintln!("skipped {what}: no GPU adapter ({e}); under CI this fails");
}

/// The third-party assets folder: `PENUMBRA_ASSETS`, else ../shared/assets beside the source
/// (as `penumbra::scene::file::assets_dir` without an `--assets` override).
pub fn assets_root() -> PathBuf {
    match std::env::var_os("PENUMBRA_ASSETS") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets"),
    }
}

/// `path` (a third-party asset) is missing for `what`: fails where `PENUMBRA_REQUIRE_ASSETS`
/// is set, else prints why it is skipped.
pub fn missing_asset(what: &str, path: &Path) {
    assert!(
        !truthy("PENUMBRA_REQUIRE_ASSETS"),
        "{what}: asset {} missing, and PENUMBRA_REQUIRE_ASSETS says this machine has the third-party assets",
        path.display()
    );
    eprintln!("skipped {what}: asset {} not present", path.display());
}

/// The third-party asset `rel` (relative to [`assets_root`]), or `None` after
/// [`missing_asset`] where it is not there.
pub fn asset(what: &str, rel: &str) -> Option<PathBuf> {
    let p = assets_root().join(rel);
    if p.exists() {
        return Some(p);
    }
    missing_asset(what, &p);
    None
}
