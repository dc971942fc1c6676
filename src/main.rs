//! The `hzd-ndob` command line.

mod cli;

fn main() {
    // A closed pipe (`hzd-ndob model info | head`) ends the program quietly, as for any Unix
    // tool, instead of making the next print panic.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    std::process::exit(cli::run());
}
