//! Golden-file tests live in tests/golden.
