//! The `hzd-ndob` command line.

mod cli;

fn main() {
    std::process::exit(cli::run());
}
