//! ROS map_server maps: a flat `.yaml` file and the image it names (PGM, `P5` binary with
//! 8- or 16-bit samples, or `P2` plain text).
//!
//! The YAML keys, as map_server reads them:
//! - `image` (required): the image path, relative to the yaml's directory unless absolute;
//! - `resolution` (required): metres per pixel, positive;
//! - `origin` (required): `[x, y, yaw]`, the world pose of the lower-left pixel. The grid has
//!   no rotation, so a non-zero yaw is refused rather than silently dropped;
//! - `occupied_thresh`, `free_thresh` (required, as map_server requires them): in [0, 1],
//!   `free_thresh <= occupied_thresh`;
//! - `negate` (0 or 1, also `true` / `false`; default 0 — map_server requires it, we do not);
//! - `mode`: `trinary` (default), `scale` or `raw`.
//!
//! Each pixel value `v` (scaled to 0..=255 when the PGM's maxval is not 255) becomes, as in
//! ROS 1 map_server's `image_loader.cpp`: with `negate`, `v = 255 - v`; then in `raw` mode the
//! value is `v` itself (`v` > 100 is not a valid cell value and reads as unknown, -1, which is
//! what map_server's `int8` wrap gives for the usual 255); otherwise `p = (255 - v) / 255`,
//! `p > occupied_thresh` -> 100, `p < free_thresh` -> 0, else -1 in `trinary` and
//! `1 + 98 * (p - free_thresh) / (occupied_thresh - free_thresh)` in `scale`.
//! Image row 0 is the top, so pixel `(col, row)` is cell `(col, height - 1 - row)`.
//!
//! The YAML reader takes one `key: value` per line, `#` comments, single- or double-quoted
//! strings, flow lists `[a, b, c]` and a leading `---`; nested mappings and block lists are
//! refused with their line (map_server files never use them). NaN or infinite numbers are
//! refused.
use super::{movingai::lines, read_file, read_file_limited, MAX_YAML_BYTES};
use crate::grid::{GridError, OccupancyGrid};
use std::path::{Path, PathBuf};

/// How pixel values become cell values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapMode {
    /// Free, occupied or unknown (-1).
    Trinary,
    /// Free, occupied, or a value in 1..=99 between the thresholds.
    Scale,
    /// The pixel value itself.
    Raw,
}

/// The parsed `.yaml` of a map_server map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// The image, resolved against the yaml's directory.
    pub image: PathBuf,
    /// Metres per pixel.
    pub resolution: f64,
    /// `[x, y, yaw]` of the lower-left pixel.
    pub origin: [f64; 3],
    /// Whether black means free.
    pub negate: bool,
    /// Occupancy probability above which a cell is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free.
    pub free_thresh: f64,
    /// Pixel interpretation.
    pub mode: MapMode,
}

/// A decoded grey image, samples scaled to 0..=255, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct GreyImage {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major samples, `pixels[row*width + col]`.
    pub pixels: Vec<u8>,
}

fn field_err(path: &str, field: &str, message: impl Into<String>) -> GridError {
    GridError::Field { path: path.to_string(), field: field.to_string(), message: message.into() }
}

/// A scalar or flow-list value of the flat YAML, with the line it came from.
#[derive(Debug, Clone)]
struct Value {
    line: usize,
    text: String,
    list: Option<Vec<String>>,
}

fn unquote(s: &str) -> Option<&str> {
    let b = s.as_bytes();
    if b.len() >= 2 && ((b[0] == b'"' && b[b.len() - 1] == b'"') || (b[0] == b'\'' && b[b.len() - 1] == b'\'')) {
        Some(&s[1..s.len() - 1])
    } else {
        None
    }
}

/// Cuts a `#` comment that is not inside quotes.
fn strip_comment(s: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut prev_space = true;
    for (i, c) in s.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' && prev_space => return &s[..i],
            None => {}
        }
        prev_space = c.is_whitespace();
    }
    s
}

/// Parses map_server's flat YAML into `(key, value)` pairs.
fn parse_flat_yaml(bytes: &[u8], path: &str) -> Result<Vec<(String, Value)>, GridError> {
    let line_err = |line: usize, message: String| GridError::Line { path: path.to_string(), line, message };
    let mut out: Vec<(String, Value)> = Vec::new();
    for (n, raw) in lines(bytes) {
        let text = std::str::from_utf8(raw).map_err(|_| line_err(n, "line is not UTF-8".into()))?;
        let text = text.trim_start_matches('\u{feff}');
        let body = strip_comment(text);
        if body.trim().is_empty() || body.trim() == "---" {
            continue;
        }
        if body.starts_with(char::is_whitespace) || body.trim_start().starts_with('-') {
            return Err(line_err(n, format!("nested or block YAML is not supported: {:?}", text.trim())));
        }
        let Some((key, value)) = body.split_once(':') else {
            return Err(line_err(n, format!("expected `key: value`, got {:?}", text.trim())));
        };
        let key = key.trim();
        let key = unquote(key).unwrap_or(key);
        let value = value.trim();
        if key.is_empty() {
            return Err(line_err(n, "empty key".into()));
        }
        if value.is_empty() {
            return Err(line_err(n, format!("`{key}` has no value (nested YAML is not supported)")));
        }
        if out.iter().any(|(k, _)| k == key) {
            return Err(line_err(n, format!("`{key}` appears twice")));
        }
        let v = if let Some(inner) = value.strip_prefix('[') {
            let Some(inner) = inner.strip_suffix(']') else {
                return Err(line_err(n, format!("`{key}`: unterminated list {value:?}")));
            };
            let items: Vec<String> = if inner.trim().is_empty() {
                Vec::new()
            } else {
                inner.split(',').map(|s| s.trim().to_string()).collect()
            };
            Value { line: n, text: value.to_string(), list: Some(items) }
        } else if let Some(s) = unquote(value) {
            Value { line: n, text: s.to_string(), list: None }
        } else {
            Value { line: n, text: value.to_string(), list: None }
        };
        out.push((key.to_string(), v));
    }
    Ok(out)
}

fn parse_number(path: &str, field: &str, s: &str) -> Result<f64, GridError> {
    let v: f64 = s.trim().parse().map_err(|_| field_err(path, field, format!("{s:?} is not a number")))?;
    if !v.is_finite() {
        return Err(field_err(path, field, format!("{s:?} is not a finite number")));
    }
    Ok(v)
}

/// Parses the text of a map_server `.yaml`; `yaml_path` names it in errors and anchors a
/// relative `image`.
///
/// # Errors
/// [`GridError::Line`] for a line the flat reader cannot take, [`GridError::Field`] for a
/// missing, malformed, non-finite or out-of-range key.
pub fn parse_map_yaml(bytes: &[u8], yaml_path: &Path) -> Result<MapYaml, GridError> {
    let path = yaml_path.display().to_string();
    let path = path.as_str();
    let pairs = parse_flat_yaml(bytes, path)?;
    let get = |k: &str| pairs.iter().find(|(key, _)| key == k).map(|(_, v)| v);
    let need = |k: &str| get(k).ok_or_else(|| field_err(path, k, "missing"));
    let scalar = |k: &str, v: &Value| -> Result<String, GridError> {
        if v.list.is_some() {
            return Err(field_err(path, k, format!("line {}: expected a single value, got a list", v.line)));
        }
        Ok(v.text.clone())
    };

    let image_v = need("image")?;
    let image_s = scalar("image", image_v)?;
    if image_s.is_empty() {
        return Err(field_err(path, "image", "empty path"));
    }
    let image = PathBuf::from(&image_s);
    let image = if image.is_absolute() {
        image
    } else {
        yaml_path.parent().map(|d| d.join(&image)).unwrap_or(image)
    };

    let resolution = parse_number(path, "resolution", &scalar("resolution", need("resolution")?)?)?;
    if resolution <= 0.0 {
        return Err(field_err(path, "resolution", format!("must be positive, got {resolution}")));
    }
    use nomopp_proto::validate::{MAX_COORD_M, MAX_RESOLUTION_M, MIN_RESOLUTION_M};
    if !(MIN_RESOLUTION_M..=MAX_RESOLUTION_M).contains(&resolution) {
        return Err(field_err(path, "resolution", format!("{resolution} is outside [{MIN_RESOLUTION_M}, {MAX_RESOLUTION_M}]")));
    }

    let origin_v = need("origin")?;
    let Some(items) = &origin_v.list else {
        return Err(field_err(path, "origin", format!("expected [x, y, yaw], got {:?}", origin_v.text)));
    };
    if items.len() != 3 {
        return Err(field_err(path, "origin", format!("expected [x, y, yaw], got {} values", items.len())));
    }
    let mut origin = [0.0; 3];
    for (o, s) in origin.iter_mut().zip(items) {
        *o = parse_number(path, "origin", s)?;
    }
    if origin[..2].iter().any(|o| o.abs() > MAX_COORD_M) {
        return Err(field_err(path, "origin", format!("[{}, {}] is beyond +-{MAX_COORD_M} m", origin[0], origin[1])));
    }
    if origin[2] != 0.0 {
        return Err(field_err(path, "origin", format!("yaw {} is not supported: grids are axis-aligned", origin[2])));
    }

    let occupied_thresh = parse_number(path, "occupied_thresh", &scalar("occupied_thresh", need("occupied_thresh")?)?)?;
    let free_thresh = parse_number(path, "free_thresh", &scalar("free_thresh", need("free_thresh")?)?)?;
    for (k, v) in [("occupied_thresh", occupied_thresh), ("free_thresh", free_thresh)] {
        if !(0.0..=1.0).contains(&v) {
            return Err(field_err(path, k, format!("must be in [0, 1], got {v}")));
        }
    }
    if free_thresh > occupied_thresh {
        return Err(field_err(path, "free_thresh", format!("{free_thresh} is above occupied_thresh {occupied_thresh}")));
    }

    let negate = match get("negate") {
        None => false,
        Some(v) => match scalar("negate", v)?.as_str() {
            "0" | "false" | "False" => false,
            "1" | "true" | "True" => true,
            other => return Err(field_err(path, "negate", format!("expected 0 or 1, got {other:?}"))),
        },
    };
    let mode = match get("mode") {
        None => MapMode::Trinary,
        Some(v) => match scalar("mode", v)?.as_str() {
            "trinary" => MapMode::Trinary,
            "scale" => MapMode::Scale,
            "raw" => MapMode::Raw,
            other => return Err(field_err(path, "mode", format!("expected trinary, scale or raw, got {other:?}"))),
        },
    };
    Ok(MapYaml { image, resolution, origin, negate, occupied_thresh, free_thresh, mode })
}

/// Reads one whitespace-separated header token of a PGM, skipping `#` comments.
fn pgm_token<'a>(bytes: &'a [u8], pos: &mut usize) -> Option<&'a [u8]> {
    loop {
        while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
            *pos += 1;
        }
        if *pos < bytes.len() && bytes[*pos] == b'#' {
            while *pos < bytes.len() && bytes[*pos] != b'\n' {
                *pos += 1;
            }
            continue;
        }
        break;
    }
    let start = *pos;
    while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() && bytes[*pos] != b'#' {
        *pos += 1;
    }
    (start < *pos).then(|| &bytes[start..*pos])
}

fn pgm_number(bytes: &[u8], pos: &mut usize, path: &str, field: &str) -> Result<usize, GridError> {
    let tok = pgm_token(bytes, pos).ok_or_else(|| field_err(path, field, "missing (end of file)"))?;
    std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
        .ok_or_else(|| field_err(path, field, format!("{:?} is not a non-negative integer", String::from_utf8_lossy(tok))))
}

/// Decodes a PGM image (`P5` with maxval up to 65535, or `P2`); samples are scaled to
/// 0..=255 (`round(v * 255 / maxval)`) when maxval is not 255.
///
/// # Errors
/// [`GridError::Field`] naming `magic`, `width`, `height`, `maxval` or `pixels`.
pub fn parse_pgm(bytes: &[u8], path: &str) -> Result<GreyImage, GridError> {
    let mut pos = 0;
    let magic = pgm_token(bytes, &mut pos).unwrap_or(b"");
    let plain = match magic {
        b"P5" => false,
        b"P2" => true,
        other => {
            return Err(field_err(path, "magic", format!(
                "{:?} is not a grey PGM (expected P5 or P2)",
                String::from_utf8_lossy(&other[..other.len().min(8)])
            )))
        }
    };
    let width = pgm_number(bytes, &mut pos, path, "width")?;
    let height = pgm_number(bytes, &mut pos, path, "height")?;
    let maxval = pgm_number(bytes, &mut pos, path, "maxval")?;
    if width == 0 || height == 0 {
        return Err(field_err(path, "width", format!("image is {width} x {height}")));
    }
    if !(1..=65535).contains(&maxval) {
        return Err(field_err(path, "maxval", format!("{maxval} is outside 1..=65535")));
    }
    let n = width
        .checked_mul(height)
        .filter(|n| *n as u64 <= nomopp_proto::validate::Limits::default().max_map_cells)
        .ok_or_else(|| field_err(path, "width", format!("image {width} x {height} is too large")))?;
    let scale = |v: usize| -> u8 {
        if maxval == 255 {
            v as u8
        } else {
            ((v as u64 * 255 + maxval as u64 / 2) / maxval as u64) as u8
        }
    };
    let mut pixels = Vec::with_capacity(n);
    if plain {
        for i in 0..n {
            let v = pgm_number(bytes, &mut pos, path, "pixels")
                .map_err(|_| field_err(path, "pixels", format!("sample {i} of {n} is missing or malformed")))?;
            if v > maxval {
                return Err(field_err(path, "pixels", format!("sample {i} = {v} is above maxval {maxval}")));
            }
            pixels.push(scale(v));
        }
    } else {
        // Exactly one whitespace byte separates maxval from the samples.
        if pos >= bytes.len() || !bytes[pos].is_ascii_whitespace() {
            return Err(field_err(path, "pixels", "no sample data after the header"));
        }
        pos += 1;
        let wide = maxval > 255;
        let need = if wide { 2 * n } else { n };
        let body = &bytes[pos..];
        if body.len() < need {
            return Err(field_err(path, "pixels", format!("{} bytes of samples, {width} x {height} needs {need}", body.len())));
        }
        for i in 0..n {
            let v = if wide { ((body[2 * i] as usize) << 8) | body[2 * i + 1] as usize } else { body[i] as usize };
            if v > maxval {
                return Err(field_err(path, "pixels", format!("sample {i} = {v} is above maxval {maxval}")));
            }
            pixels.push(scale(v));
        }
    }
    Ok(GreyImage { width, height, pixels })
}

/// The cell value map_server gives a pixel (see the module docs).
pub fn pixel_to_value(v: u8, yaml: &MapYaml) -> i8 {
    let v = if yaml.negate { 255 - v } else { v };
    if yaml.mode == MapMode::Raw {
        return if v <= 100 { v as i8 } else { -1 };
    }
    let p = (255.0 - v as f64) / 255.0;
    if p > yaml.occupied_thresh {
        100
    } else if p < yaml.free_thresh {
        0
    } else if yaml.mode == MapMode::Trinary {
        -1
    } else {
        let ratio = (p - yaml.free_thresh) / (yaml.occupied_thresh - yaml.free_thresh);
        let ratio = if ratio.is_finite() { ratio } else { 0.0 };
        (1.0 + 98.0 * ratio) as i8
    }
}

/// Builds the grid from a parsed yaml and its decoded image.
///
/// # Errors
/// [`GridError::Invalid`] if the numbers do not make a grid.
pub fn grid_from_image(yaml: &MapYaml, img: &GreyImage) -> Result<OccupancyGrid, GridError> {
    let (w, h) = (img.width, img.height);
    let mut data = vec![0i8; w * h];
    for row in 0..h {
        let cy = h - 1 - row;
        for col in 0..w {
            data[cy * w + col] = pixel_to_value(img.pixels[row * w + col], yaml);
        }
    }
    OccupancyGrid::new(w, h, yaml.resolution, (yaml.origin[0], yaml.origin[1]), data)
}

/// Loads a map_server `.yaml` and the image it names.
///
/// # Errors
/// [`GridError::Io`] for either file, then as [`parse_map_yaml`], [`parse_pgm`] and
/// [`grid_from_image`].
pub fn load_ros_map(yaml_path: &Path) -> Result<OccupancyGrid, GridError> {
    let yaml = parse_map_yaml(&read_file_limited(yaml_path, MAX_YAML_BYTES)?, yaml_path)?;
    let img_bytes = read_file(&yaml.image)?;
    let img = parse_pgm(&img_bytes, &yaml.image.display().to_string())?;
    grid_from_image(&yaml, &img)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yaml(text: &str) -> Result<MapYaml, GridError> {
        parse_map_yaml(text.as_bytes(), Path::new("/maps/m.yaml"))
    }

    const GOOD: &str = "image: m.pgm\nresolution: 0.05\norigin: [-1.5, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

    #[test]
    fn reads_map_server_yaml() {
        let y = yaml(GOOD).unwrap();
        assert_eq!(y.image, Path::new("/maps/m.pgm"));
        assert_eq!((y.resolution, y.origin, y.negate, y.mode), (0.05, [-1.5, 2.0, 0.0], false, MapMode::Trinary));
        let y = yaml("# c\n---\nimage: \"/abs/x y.pgm\"  # c\nresolution: 1\norigin: [0,0,0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\nmode: scale\nnegate: 1\n").unwrap();
        assert_eq!(y.image, Path::new("/abs/x y.pgm"));
        assert!(y.negate && y.mode == MapMode::Scale);
    }

    #[test]
    fn refuses_bad_yaml() {
        let cases: Vec<(String, &str)> = vec![
            (GOOD.replace("resolution: 0.05", "resolution: nan"), "resolution"),
            (GOOD.replace("resolution: 0.05", "resolution: inf"), "resolution"),
            (GOOD.replace("resolution: 0.05", "resolution: -1"), "resolution"),
            (GOOD.replace("resolution: 0.05", "resolution: 1e300"), "resolution"),
            (GOOD.replace("resolution: 0.05", "resolution: 1e-300"), "resolution"),
            (GOOD.replace("[-1.5, 2.0, 0.0]", "[1e308, 2, 0]"), "origin"),
            (GOOD.replace("resolution: 0.05\n", ""), "resolution"),
            (GOOD.replace("image: m.pgm\n", ""), "image"),
            (GOOD.replace("[-1.5, 2.0, 0.0]", "[1, 2]"), "origin"),
            (GOOD.replace("[-1.5, 2.0, 0.0]", "[1, 2, 0.5]"), "origin"),
            (GOOD.replace("[-1.5, 2.0, 0.0]", "[1, NaN, 0]"), "origin"),
            (GOOD.replace("[-1.5, 2.0, 0.0]", "7"), "origin"),
            (GOOD.replace("negate: 0", "negate: 2"), "negate"),
            (GOOD.replace("free_thresh: 0.196", "free_thresh: 0.9"), "free_thresh"),
            (GOOD.replace("occupied_thresh: 0.65", "occupied_thresh: 1.5"), "occupied_thresh"),
            (format!("{GOOD}mode: fancy\n"), "mode"),
        ];
        for (text, field) in cases {
            match yaml(&text) {
                Err(GridError::Field { field: f, .. }) => assert_eq!(f, field, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        for (text, line) in [
            (format!("{GOOD}resolution: 2\n"), 7),
            (format!("{GOOD}nested:\n  a: 1\n"), 7),
            (format!("{GOOD}just words\n"), 7),
            (format!("{GOOD}- item\n"), 7),
            (format!("{GOOD}origin2: [1, 2\n"), 7),
        ] {
            match yaml(&text) {
                Err(GridError::Line { line: l, .. }) => assert_eq!(l, line, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }

    #[test]
    fn decodes_pgm_variants() {
        let p5 = [b"P5\n# comment\n2 1\n255\n".as_slice(), &[0u8, 255]].concat();
        assert_eq!(parse_pgm(&p5, "a.pgm").unwrap().pixels, vec![0, 255]);
        let p5w = [b"P5 2 1 65535\n".as_slice(), &[0u8, 0, 0xff, 0xff]].concat();
        assert_eq!(parse_pgm(&p5w, "a.pgm").unwrap().pixels, vec![0, 255]);
        let p2 = b"P2\n3 1\n15\n0 15 # c\n 8\n";
        assert_eq!(parse_pgm(p2, "a.pgm").unwrap().pixels, vec![0, 255, 136]);
        for (bad, field) in [
            (&b"P6\n1 1\n255\n\0"[..], "magic"),
            (b"P5\n1", "height"),
            (b"P5\n1 1\n0\n\0", "maxval"),
            (b"P5\nx 1\n255\n\0", "width"),
            (b"P5\n2 2\n255\n\0\0", "pixels"),
            (b"P2\n2 1\n9\n1 10\n", "pixels"),
            (b"P2\n2 1\n9\n1\n", "pixels"),
        ] {
            match parse_pgm(bad, "a.pgm") {
                Err(GridError::Field { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn pixels_follow_map_server() {
        let mut y = yaml(GOOD).unwrap();
        assert_eq!(pixel_to_value(254, &y), 0);
        assert_eq!(pixel_to_value(0, &y), 100);
        assert_eq!(pixel_to_value(205, &y), -1);
        y.negate = true;
        assert_eq!(pixel_to_value(0, &y), 0);
        assert_eq!(pixel_to_value(255, &y), 100);
        y.negate = false;
        y.mode = MapMode::Scale;
        let mid = pixel_to_value(150, &y);
        assert!((1..=99).contains(&mid), "{mid}");
        y.mode = MapMode::Raw;
        assert_eq!((pixel_to_value(42, &y), pixel_to_value(255, &y)), (42, -1));
    }

    #[test]
    fn image_row_zero_is_the_top() {
        let y = yaml(GOOD).unwrap();
        let img = GreyImage { width: 2, height: 2, pixels: vec![0, 254, 254, 254] };
        let g = grid_from_image(&y, &img).unwrap();
        assert_eq!(g.value(0, 1), 100);
        assert_eq!(g.value(0, 0), 0);
        assert_eq!(g.origin(), (-1.5, 2.0));
    }
}
