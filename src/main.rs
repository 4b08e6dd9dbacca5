//! The `dynservo` command: parses the arguments and hands them to the library.

use clap::Parser;

fn main() {
    let cli = dynservo::cli::Cli::parse();
    std::process::exit(dynservo::cli::execute(cli));
}
