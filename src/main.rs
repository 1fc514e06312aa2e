//! The `quakedrive` command line; everything lives in [`quakedrive::cli`].

fn main() -> std::process::ExitCode {
    quakedrive::cli::main()
}
