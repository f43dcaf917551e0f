//! Shared by the GPU test files: the engine, opened once per test binary.
//!
//! With no adapter at all (not even lavapipe) a GPU test skips with a loud
//! message; with `FAILMODE_REQUIRE_GPU=1` (set by `.ci/run`) it fails instead.

use failmode::backend::gpu::GpuEngine;
use failmode::backend::gpu::device::Want;
use std::sync::OnceLock;

/// The GPU engine, or `None` (after the skip message) where there is none.
pub fn gpu() -> Option<&'static GpuEngine> {
    static ENGINE: OnceLock<Option<GpuEngine>> = OnceLock::new();
    let e = ENGINE.get_or_init(|| GpuEngine::open(Want::Any, false).expect("opening the GPU"));
    if e.is_none() {
        if std::env::var("FAILMODE_REQUIRE_GPU").as_deref() == Ok("1") {
            panic!(
                "FAILMODE_REQUIRE_GPU=1 but no GPU adapter was found (install mesa-vulkan-drivers)"
            );
        }
        eprintln!(
            "\n!!!!!!!! SKIP: no GPU adapter (not even lavapipe); GPU test not run !!!!!!!!\n"
        );
    }
    e.as_ref()
}
