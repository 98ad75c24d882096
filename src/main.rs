//! The `sweep` binary: installs the huge-page allocator, parses the command line and maps errors
//! to exit codes.

use std::process::ExitCode;

use sweep::hugepages::HugePages;

#[global_allocator]
static ALLOCATOR: HugePages = HugePages;

fn main() -> ExitCode {
    HugePages::configure_from_env();
    sweep::cli::main()
}
