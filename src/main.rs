//! The `forensics` binary: see `forensics --help`.

/// mimalloc rather than glibc's malloc: the diagnostics run per loop and per
/// window on rayon's threads, and glibc kept their freed buffers in
/// per-thread arenas (about 350 MB of the quarter replay's peak).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    forensics::cli::main()
}
