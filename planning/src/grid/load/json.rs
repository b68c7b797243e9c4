//! The contract's JSON Map (`{"width", "height", "resolution", "origin": {"x", "y"}, "data"}`)
//! read from a file, through the same validation as a Map arriving over the network
//! (`nomopp_proto::validate::decode_map` with default limits: finite numbers, positive
//! resolution, `data.len() == width*height`, values in -1..=100).
use super::read_file;
use crate::grid::{GridError, OccupancyGrid};
use nomopp_proto::validate::{decode_map, Limits};
use std::path::Path;

/// Parses a Map JSON document; `path` only names the source in errors.
///
/// # Errors
/// [`GridError::Field`] (field `Map`) with the validator's message, which names the
/// offending field; [`GridError::Invalid`] if the grid cannot be built.
pub fn parse_json_map(bytes: &[u8], path: &str) -> Result<OccupancyGrid, GridError> {
    let map = decode_map(bytes, &Limits::default()).map_err(|e| GridError::Field {
        path: path.to_string(),
        field: "Map".into(),
        message: e.message,
    })?;
    let origin = (map.origin.x, map.origin.y);
    OccupancyGrid::new(map.width as usize, map.height as usize, map.resolution, origin, map.data)
}

/// Loads a Map JSON file.
///
/// # Errors
/// [`GridError::Io`] if unreadable, then as [`parse_json_map`].
pub fn load_json_map(path: &Path) -> Result<OccupancyGrid, GridError> {
    let bytes = read_file(path)?;
    parse_json_map(&bytes, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_contract_layout() {
        let g = parse_json_map(
            br#"{"width":3,"height":2,"resolution":0.5,"origin":{"x":-1,"y":2},"data":[0,0,100,-1,0,0]}"#,
            "m.json",
        )
        .unwrap();
        assert_eq!((g.width(), g.height(), g.resolution(), g.origin()), (3, 2, 0.5, (-1.0, 2.0)));
        assert!(g.is_blocked(2, 0, false) && g.is_blocked(0, 1, false) && !g.is_blocked(0, 1, true));
    }

    #[test]
    fn refuses_bad_maps_naming_the_file() {
        for bad in [
            &br#"{"width":3,"height":2,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0]}"#[..],
            br#"{"width":1,"height":1,"resolution":-1,"origin":{"x":0,"y":0},"data":[0]}"#,
            br#"{"width":1,"height":1,"resolution":1,"origin":{"x":0,"y":0},"data":[101]}"#,
            br#"{"width":1,"height":1,"resolution":1e999,"origin":{"x":0,"y":0},"data":[0]}"#,
            br#"{"width":1,"height":1"#,
        ] {
            let e = parse_json_map(bad, "bad.json").unwrap_err();
            assert!(matches!(e, GridError::Field { .. }), "{e}");
            assert!(e.to_string().starts_with("bad.json: field `Map`"), "{e}");
        }
    }
}
