//! sim-client: not built yet (issue 5). Prints what it will do and exits non-zero.
fn main() {
    eprintln!("sim-client: the simulator is not implemented yet (issue 5)");
    std::process::exit(2);
}
