//! The `centroidal` command line: thin wrappers over the workspace's crates.
mod cli;

fn main() {
    std::process::exit(cli::main_entry());
}
