//! Standard output of every command. A reader that goes away early
//! (`failmode list | head -1`) is not an error: the write fails with a
//! broken pipe and the command ends quietly with exit code 0, on every
//! platform (this is done on the I/O error itself, not by restoring the Unix
//! SIGPIPE default, which would end the process by a signal and not exist on
//! Windows). Any other failure to write standard output (a full disk behind a
//! redirection) ends the command with a one-line error and exit code 1.
//!
//! Commands print through the `outln!` and `out!` macros of [`crate::cli`]
//! (never `println!`, which panics on a closed pipe); a command that streams
//! many rows writes them through a buffered [`Stdout`] and passes the result
//! to [`finish`].

use std::fmt;
use std::io::{self, Write};

/// Whether `e` says that the reader of standard output has gone away.
pub fn is_closed_pipe(e: &io::Error) -> bool {
    e.kind() == io::ErrorKind::BrokenPipe
}

/// Ends the process after a failed write to standard output: quietly with
/// exit code 0 on a closed pipe, with the error and exit code 1 otherwise.
fn give_up(e: &io::Error) -> ! {
    if is_closed_pipe(e) {
        std::process::exit(0);
    }
    eprintln!("error: writing to standard output: {e}");
    std::process::exit(1);
}

/// Writes formatted text to standard output (the body of `out!`).
pub fn print(args: fmt::Arguments<'_>) {
    let mut s = io::stdout().lock();
    if let Err(e) = s.write_fmt(args).and_then(|()| s.flush()) {
        give_up(&e);
    }
}

/// Writes formatted text and a newline to standard output (the body of
/// `outln!`).
pub fn println(args: fmt::Arguments<'_>) {
    let mut s = io::stdout().lock();
    if let Err(e) = s
        .write_fmt(args)
        .and_then(|()| s.write_all(b"\n"))
        .and_then(|()| s.flush())
    {
        give_up(&e);
    }
}

/// A buffered writer to standard output for commands that stream many rows;
/// pass the outcome of the writes to [`finish`].
pub struct Stdout(io::BufWriter<io::StdoutLock<'static>>);

impl Stdout {
    /// Locks standard output behind a 64 KiB buffer.
    pub fn lock() -> Stdout {
        Stdout(io::BufWriter::with_capacity(1 << 16, io::stdout().lock()))
    }
}

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.0.flush()
    }
}

/// The end of a stream of writes to standard output: a closed pipe is a
/// normal end (`Ok`), any other error a runtime error naming standard output.
pub fn finish(res: io::Result<()>) -> crate::Result<()> {
    match res {
        Ok(()) => Ok(()),
        Err(e) if is_closed_pipe(&e) => Ok(()),
        Err(e) => Err(crate::Error::runtime(format!(
            "writing to standard output: {e}"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_closed_pipe_ends_a_stream_normally_and_other_errors_do_not() {
        assert!(finish(Err(io::Error::from(io::ErrorKind::BrokenPipe))).is_ok());
        let e = finish(Err(io::Error::other("disk full"))).unwrap_err();
        assert_eq!(e.exit_code(), 1);
        assert!(e.to_string().contains("standard output"), "{e}");
    }
}
