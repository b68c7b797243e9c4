//! Moving AI `.map` files (movingai.com/benchmarks/formats.html):
//!
//! ```text
//! type octile
//! height H
//! width W
//! map
//! <H rows of W characters>
//! ```
//!
//! Read as the contract says: `cx` = column, `cy` = row counted from the file's first row,
//! resolution 1, origin (0, 0). `.`, `G` and `S` are free (0); every other character is
//! occupied (100). CRLF line ends and a missing final newline are accepted; blank lines after
//! the last row are ignored; a short or long row, a missing row or an extra non-blank row is
//! refused with its file and line.
use super::read_file;
use crate::grid::{GridError, OccupancyGrid};
use std::path::Path;

/// Value of a Moving AI map character: 0 for `.`, `G`, `S`, else 100.
#[inline]
pub fn cell_value(c: u8) -> i8 {
    match c {
        b'.' | b'G' | b'S' => 0,
        _ => 100,
    }
}

/// Lines of a text file without their `\n` / `\r\n` ends, numbered from 1.
pub(crate) fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    let body = bytes.strip_suffix(b"\n").unwrap_or(bytes);
    let empty = bytes.is_empty();
    body.split(|b| *b == b'\n')
        .filter(move |_| !empty)
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l))
        .enumerate()
        .map(|(i, l)| (i + 1, l))
}

fn line_err(path: &str, line: usize, message: impl Into<String>) -> GridError {
    GridError::Line { path: path.to_string(), line, message: message.into() }
}

/// Parses a positive size from a header value.
fn parse_size(path: &str, line: usize, key: &str, value: &str) -> Result<usize, GridError> {
    match value.parse::<usize>() {
        Ok(v) if v > 0 => Ok(v),
        _ => Err(line_err(path, line, format!("{key} must be a positive integer, got {value:?}"))),
    }
}

/// Parses the text of a `.map` file; `path` only names the source in errors.
///
/// # Errors
/// [`GridError::Line`] naming the line: a malformed or missing header, a row of the wrong
/// length, too few or too many rows. [`GridError::Invalid`] if the sizes overflow.
pub fn parse_movingai(bytes: &[u8], path: &str) -> Result<OccupancyGrid, GridError> {
    let mut it = lines(bytes);
    let (mut width, mut height) = (None, None);
    let mut last_line = 0;
    // Header: `type`, `height`, `width` in any order, then `map`.
    loop {
        let Some((n, raw)) = it.next() else {
            return Err(line_err(path, last_line + 1, "end of file before the `map` line"));
        };
        last_line = n;
        let text = std::str::from_utf8(raw).map_err(|_| line_err(path, n, "header is not UTF-8"))?;
        let text = text.trim();
        if text.is_empty() {
            continue;
        }
        let mut words = text.split_whitespace();
        let key = words.next().unwrap_or("");
        let value = words.next();
        if words.next().is_some() {
            return Err(line_err(path, n, format!("unexpected header line {text:?}")));
        }
        match (key, value) {
            ("type", Some(_)) => {}
            ("height", Some(v)) => height = Some(parse_size(path, n, "height", v)?),
            ("width", Some(v)) => width = Some(parse_size(path, n, "width", v)?),
            ("map", None) => break,
            _ => return Err(line_err(path, n, format!("unexpected header line {text:?}"))),
        }
    }
    let map_line = last_line;
    let Some(width) = width else { return Err(line_err(path, map_line, "no `width` before `map`")) };
    let Some(height) = height else { return Err(line_err(path, map_line, "no `height` before `map`")) };
    let cells = width
        .checked_mul(height)
        .filter(|c| *c <= nomopp_proto::validate::Limits::default().max_map_cells as usize)
        .ok_or_else(|| GridError::Invalid(format!("{path}: {width} x {height} cells is too large")))?;
    let mut data = Vec::with_capacity(cells);
    for row in 0..height {
        let Some((n, raw)) = it.next() else {
            return Err(line_err(path, last_line + 1, format!("missing row {row}: the header says height {height}")));
        };
        last_line = n;
        if raw.len() != width {
            return Err(line_err(path, n, format!("row {row} has {} cells, the header says width {width}", raw.len())));
        }
        data.extend(raw.iter().map(|c| cell_value(*c)));
    }
    for (n, raw) in it {
        if !raw.iter().all(u8::is_ascii_whitespace) {
            return Err(line_err(path, n, format!("extra row after the {height} the header announces")));
        }
    }
    OccupancyGrid::new(width, height, 1.0, (0.0, 0.0), data)
}

/// Loads a `.map` file.
///
/// # Errors
/// [`GridError::Io`] if unreadable, then as [`parse_movingai`].
pub fn load_movingai(path: &Path) -> Result<OccupancyGrid, GridError> {
    let bytes = read_file(path)?;
    parse_movingai(&bytes, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_cy_from_the_top_and_only_dot_g_s_are_free() {
        let g = parse_movingai(b"type octile\nheight 2\nwidth 4\nmap\n.GS@\nTW.O", "m.map").unwrap();
        assert_eq!((g.width(), g.height(), g.resolution(), g.origin()), (4, 2, 1.0, (0.0, 0.0)));
        assert_eq!(g.data(), &[0, 0, 0, 100, 100, 100, 0, 100]);
    }

    #[test]
    fn crlf_and_trailing_blank_lines_are_fine() {
        let a = parse_movingai(b"type octile\r\nheight 1\r\nwidth 2\r\nmap\r\n.@\r\n\r\n", "m.map").unwrap();
        assert_eq!(a.data(), &[0, 100]);
    }

    #[test]
    fn bad_rows_name_the_line() {
        let e = parse_movingai(b"type octile\nheight 2\nwidth 3\nmap\n...\n..\n", "m.map").unwrap_err();
        assert!(matches!(e, GridError::Line { line: 6, .. }), "{e}");
        let e = parse_movingai(b"type octile\nheight 1\nwidth 3\nmap\n....\n", "m.map").unwrap_err();
        assert!(matches!(e, GridError::Line { line: 5, .. }), "{e}");
        let e = parse_movingai(b"type octile\nheight 2\nwidth 3\nmap\n...\n", "m.map").unwrap_err();
        assert!(matches!(e, GridError::Line { line: 6, .. }), "{e}");
        let e = parse_movingai(b"type octile\nheight 1\nwidth 3\nmap\n...\n...\n", "m.map").unwrap_err();
        assert!(matches!(e, GridError::Line { line: 6, .. }), "{e}");
        let e = parse_movingai(b"type octile\nheight x\nwidth 3\nmap\n", "m.map").unwrap_err();
        assert!(matches!(e, GridError::Line { line: 2, .. }), "{e}");
        let e = parse_movingai(b"type octile\nwidth 3\nmap\n...\n", "m.map").unwrap_err();
        assert!(matches!(e, GridError::Line { line: 3, .. }), "{e}");
        let e = parse_movingai(b"", "m.map").unwrap_err();
        assert!(matches!(e, GridError::Line { line: 1, .. }), "{e}");
    }
}
