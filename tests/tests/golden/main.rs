#[test] fn placeholder() {}

mod simulate;
