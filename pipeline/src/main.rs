//! The `corridor` binary: everything lives in the library (`corridor_pipeline::cli`).
fn main() {
    std::process::exit(corridor_pipeline::run());
}
