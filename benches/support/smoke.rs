//! The one smoke mode of every bench: a small run that only checks the bench still
//! builds, runs and gets sane answers, in seconds, instead of measuring. Include with
//! `#[path = "support/smoke.rs"] mod smoke;`.
//!
//! A bench runs as a smoke test when
//! - `CENTROIDAL_BENCH_SMOKE=1` is set (what scripts/test.sh sets; also
//!   `CENTROIDAL_BENCH_SMOKE=1 cargo bench` runs every bench's smoke test), or
//! - it is started without `--bench`, as `cargo test --all-targets` runs bench targets
//!   (`cargo bench` passes `--bench`).
//!
//! `CENTROIDAL_BENCH_SMOKE=0` (or unset) under `cargo bench` measures in full.

/// The environment variable of the smoke mode.
pub const SMOKE_VAR: &str = "CENTROIDAL_BENCH_SMOKE";

/// Whether this run is a smoke test (see the module documentation).
pub fn smoke() -> bool {
    let forced = std::env::var(SMOKE_VAR).is_ok_and(|v| !v.is_empty() && v != "0");
    forced || !std::env::args().any(|a| a == "--bench")
}

/// The line every smoke run ends with, so that a log shows which benches ran as smoke.
pub fn done(bench: &str, what: &str) {
    println!("bench smoke run ({bench}): {what}; `cargo bench --bench {bench}` measures");
}
