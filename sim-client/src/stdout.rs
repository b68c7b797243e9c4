//! Writing to standard output when its reader may go away. `println!` panics on a closed
//! pipe (`sim-client show fleet | head`); [`print`] returns the error instead, and
//! [`Closed`] tells a closed reader (a clean end: nobody wants more output) from a real
//! write failure.
use std::io::Write;

/// Why a write to standard output failed.
#[derive(Debug, thiserror::Error)]
pub enum Closed {
    /// The reader closed the pipe: stop printing, exit cleanly.
    #[error("standard output closed")]
    Pipe,
    /// Any other failure (disk full, ...).
    #[error("writing standard output: {0}")]
    Io(std::io::Error),
}

/// Writes `text` to standard output and flushes it.
///
/// # Errors
/// [`Closed::Pipe`] when the reader is gone, [`Closed::Io`] for other failures.
pub fn print(text: &str) -> Result<(), Closed> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes()).and_then(|()| out.flush()).map_err(|e| {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            Closed::Pipe
        } else {
            Closed::Io(e)
        }
    })
}
