//! The one integration-test binary of `corridor-tests` (golden-file pipeline tests).
//! `GOLDEN_BLESS=1 cargo test --workspace --locked --test golden` rewrites the expected files.

mod bad_input;
mod fixtures;
mod merge_prop;
mod mpc;
mod stats;
mod util;

mod simulate;
mod corridor;
mod dp;

mod highway;
mod formats;
mod synth_truth;
mod pmp;
