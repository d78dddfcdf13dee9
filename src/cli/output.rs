//! Writing to stdout and stderr without panicking.
//!
//! `println!` panics when stdout is closed or full; the commands print through [`print`]
//! instead, which returns the error: a closed pipe ends the command quietly with status 141 (as
//! if killed by `SIGPIPE`, the shells' convention), any other write error is a one-line error.
//! Messages to stderr go through [`note`] (the `eprintln!` of this module tree), which ignores
//! write errors: there is nowhere left to report them.

use std::fmt;
use std::io::{self, Write};

/// The path that names stdout in errors.
pub const STDOUT: &str = "<stdout>";

/// The exit status of a command whose stdout was closed under it (128 + `SIGPIPE`).
pub const BROKEN_PIPE_STATUS: u8 = 141;

/// Write `text` to stdout and flush it.
pub fn print(text: &str) -> rcal::Result<()> {
    let mut out = io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| rcal::Error::io(STDOUT, e))
}

/// Write `line` and a newline to stdout and flush it.
pub fn print_line(line: impl fmt::Display) -> rcal::Result<()> {
    print(&format!("{line}\n"))
}

/// Write a message line to stderr, ignoring write errors.
pub fn note(args: fmt::Arguments<'_>) {
    let mut err = io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
}

/// `true` when `e` is a write to a closed stdout.
pub fn is_broken_pipe(e: &rcal::Error) -> bool {
    matches!(e, rcal::Error::Io { path, source }
        if path == STDOUT && source.kind() == io::ErrorKind::BrokenPipe)
}
