//! The `quadbatch` command-line tool.

mod cli;

fn main() -> std::process::ExitCode {
    // Rust ignores SIGPIPE, so printing to a closed pipe (`quadbatch bench | head -1`)
    // fails inside `println!`, which panics. Restored to its default, the signal ends the
    // tool quietly, as it does `cat` or `grep`.
    #[cfg(unix)]
    // SAFETY: `signal` with a standard signal number and `SIG_DFL` only resets that
    // signal's disposition; it runs before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match cli::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", cli::error_text(&e));
            std::process::ExitCode::from(2)
        }
    }
}
