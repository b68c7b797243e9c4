//! Moving AI `.scen` scenario files: a `version 1` line, then one problem per line with nine
//! TAB-separated fields: bucket, map, map width, map height, start x, start y, goal x,
//! goal y, optimal length (sqrt(2) diagonals, no corner cutting). x is the column and y the
//! row from the top, which is `(cx, cy)` of the grid as [`super::movingai`] reads it.
//!
//! Fields may also be separated by runs of spaces when a line has no TAB. Blank lines are
//! skipped (hog2's `den312d.map.scen` ends with one).
use super::movingai::lines;
use super::read_file;
use crate::grid::GridError;
use std::path::Path;

/// One scenario row.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenEntry {
    /// 1-based line in the file.
    pub line: usize,
    /// Difficulty bucket.
    pub bucket: u32,
    /// The map column as written (may include a directory).
    pub map: String,
    /// Map width the row was made for.
    pub map_width: usize,
    /// Map height the row was made for.
    pub map_height: usize,
    /// Start cell (column, row).
    pub start: (usize, usize),
    /// Goal cell (column, row).
    pub goal: (usize, usize),
    /// Optimal length in cells, as printed in the file.
    pub optimal_length: f64,
}

fn line_err(path: &str, line: usize, message: impl Into<String>) -> GridError {
    GridError::Line { path: path.to_string(), line, message: message.into() }
}

/// Parses the text of a `.scen` file; `path` only names the source in errors.
///
/// # Errors
/// [`GridError::Line`] naming the line: a missing `version` line, a row without nine fields,
/// a field that is not a number, a non-finite or negative length.
pub fn parse_scen(bytes: &[u8], path: &str) -> Result<Vec<ScenEntry>, GridError> {
    let mut out = Vec::new();
    let mut seen_version = false;
    for (n, raw) in lines(bytes) {
        let text = std::str::from_utf8(raw).map_err(|_| line_err(path, n, "line is not UTF-8"))?;
        if text.trim().is_empty() {
            continue;
        }
        if !seen_version {
            let mut w = text.split_whitespace();
            match (w.next(), w.next(), w.next()) {
                (Some("version"), Some(v), None) if v.parse::<f64>().is_ok_and(f64::is_finite) => {
                    seen_version = true;
                    continue;
                }
                _ => return Err(line_err(path, n, format!("expected `version 1`, got {text:?}"))),
            }
        }
        let mut fields: Vec<&str> = text.split('\t').map(str::trim).collect();
        if fields.len() != 9 {
            fields = text.split_whitespace().collect();
        }
        if fields.len() != 9 {
            return Err(line_err(path, n, format!("expected 9 fields, found {}", fields.len())));
        }
        let int = |i: usize, name: &str| -> Result<usize, GridError> {
            fields[i]
                .parse::<usize>()
                .map_err(|_| line_err(path, n, format!("{name} {:?} is not a non-negative integer", fields[i])))
        };
        let length: f64 = fields[8]
            .parse()
            .map_err(|_| line_err(path, n, format!("optimal length {:?} is not a number", fields[8])))?;
        if !(length.is_finite() && length >= 0.0) {
            return Err(line_err(path, n, format!("optimal length {length} must be finite and not negative")));
        }
        out.push(ScenEntry {
            line: n,
            bucket: u32::try_from(int(0, "bucket")?).map_err(|_| line_err(path, n, "bucket too large"))?,
            map: fields[1].to_string(),
            map_width: int(2, "map width")?,
            map_height: int(3, "map height")?,
            start: (int(4, "start x")?, int(5, "start y")?),
            goal: (int(6, "goal x")?, int(7, "goal y")?),
            optimal_length: length,
        });
    }
    if !seen_version {
        return Err(line_err(path, 1, "empty scenario file: expected `version 1`"));
    }
    Ok(out)
}

/// Loads a `.scen` file.
///
/// # Errors
/// [`GridError::Io`] if unreadable, then as [`parse_scen`].
pub fn load_scen(path: &Path) -> Result<Vec<ScenEntry>, GridError> {
    let bytes = read_file(path)?;
    parse_scen(&bytes, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_rows_with_a_directory_in_the_map_column() {
        let s = parse_scen(b"version 1\n0\tmaps/dao/den312d.map\t65\t81\t10\t11\t13\t12\t3.41421\n\n", "s.scen").unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].map, "maps/dao/den312d.map");
        assert_eq!((s[0].start, s[0].goal, s[0].line), ((10, 11), (13, 12), 2));
        assert!((s[0].optimal_length - 3.41421).abs() < 1e-12);
    }

    #[test]
    fn bad_rows_name_the_line() {
        for (text, line) in [
            (&b"0\tm.map\t1\t1\t0\t0\t0\t0\t0\n"[..], 1),
            (b"version 1\n0\tm.map\t1\t1\t0\t0\t0\t0\n", 2),
            (b"version 1\n0\tm.map\t1\t1\t0\t-1\t0\t0\t0\n", 2),
            (b"version 1\n\n0\tm.map\t1\t1\t0\t0\t0\t0\tnan\n", 3),
            (b"version 1\n0\tm.map\t1\t1\t0\t0\t0\t0\tinf\n", 2),
            (b"", 1),
        ] {
            let e = parse_scen(text, "s.scen").unwrap_err();
            assert!(matches!(e, GridError::Line { line: l, .. } if l == line), "{e}");
        }
    }
}
