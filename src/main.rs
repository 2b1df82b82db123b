//! The `forensics` binary: see `forensics --help`.

fn main() -> std::process::ExitCode {
    forensics::cli::main()
}
