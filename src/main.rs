//! The `dynservo` command: parses the arguments and hands them to the library.

use clap::Parser;

fn main() {
    // Like other command-line tools, end quietly when the reader of our
    // output goes away (`dynservo inspect F.rrd | head`) instead of
    // panicking on the broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread
    // starts; no handler runs Rust code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = dynservo::cli::Cli::parse();
    std::process::exit(dynservo::cli::execute(cli));
}
