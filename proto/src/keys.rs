//! Key expressions of the contract, one function per key, built from the prefix.
//!
//! `{p}` is `nomopp` unless `--prefix` says otherwise. Ids (map, robot, obstacle) must be a
//! single key chunk: see [`valid_id`].

/// The default prefix.
pub const DEFAULT_PREFIX: &str = "nomopp";

/// `{p}/maps/{map_id}`.
pub fn map(prefix: &str, map_id: &str) -> String {
    format!("{prefix}/maps/{map_id}")
}
/// `{p}/maps/*`: every map.
pub fn maps_all(prefix: &str) -> String {
    format!("{prefix}/maps/*")
}
/// `{p}/obstacles/{map_id}/{obstacle_id}`.
pub fn obstacle(prefix: &str, map_id: &str, obstacle_id: &str) -> String {
    format!("{prefix}/obstacles/{map_id}/{obstacle_id}")
}
/// `{p}/obstacles/*/*`: every obstacle on every map.
pub fn obstacles_all(prefix: &str) -> String {
    format!("{prefix}/obstacles/*/*")
}
/// `{p}/robots/{robot_id}/state`.
pub fn robot_state(prefix: &str, robot_id: &str) -> String {
    format!("{prefix}/robots/{robot_id}/state")
}
/// `{p}/robots/*/state`.
pub fn robot_states_all(prefix: &str) -> String {
    format!("{prefix}/robots/*/state")
}
/// `{p}/plan/{robot_id}`.
pub fn plan(prefix: &str, robot_id: &str) -> String {
    format!("{prefix}/plan/{robot_id}")
}
/// `{p}/plan/*`: the planner's queryable.
pub fn plan_all(prefix: &str) -> String {
    format!("{prefix}/plan/*")
}
/// `{p}/robots/{robot_id}/replan`.
pub fn replan(prefix: &str, robot_id: &str) -> String {
    format!("{prefix}/robots/{robot_id}/replan")
}
/// `{p}/alive/planner/{instance}`: the planner's liveliness token.
pub fn alive_planner(prefix: &str, instance: &str) -> String {
    format!("{prefix}/alive/planner/{instance}")
}
/// `{p}/alive/planner/*`.
pub fn alive_planner_all(prefix: &str) -> String {
    format!("{prefix}/alive/planner/*")
}

/// `{p}/status/{instance}`: a planner service's status queryable.
pub fn status(prefix: &str, instance: &str) -> String {
    format!("{prefix}/status/{instance}")
}
/// `{p}/status/*`: every planner service's status.
pub fn status_all(prefix: &str) -> String {
    format!("{prefix}/status/*")
}

/// `{p}/schedule/{map_id}`: the fleet's schedule on a map, put by the planner service.
pub fn schedule(prefix: &str, map_id: &str) -> String {
    format!("{prefix}/schedule/{map_id}")
}

/// Longest id accepted in a key chunk.
pub const MAX_ID_LEN: usize = 128;

/// Whether `id` can stand as one key chunk: non-empty, at most [`MAX_ID_LEN`] bytes, and none
/// of `/ * $ ? # @` or whitespace (they are separators or wildcards in zenoh).
pub fn valid_id(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= MAX_ID_LEN
        && !id.chars().any(|c| matches!(c, '/' | '*' | '$' | '?' | '#' | '@') || c.is_whitespace())
}

/// The chunk after `{p}/{section}/` in `key`, e.g. the robot id of `nomopp/plan/r1`.
///
/// Returns `None` when `key` does not have that shape.
pub fn chunk_after<'k>(key: &'k str, prefix: &str, section: &str) -> Option<&'k str> {
    let rest = key.strip_prefix(prefix)?.strip_prefix('/')?.strip_prefix(section)?.strip_prefix('/')?;
    Some(rest.split('/').next().unwrap_or(rest))
}

/// `(map_id, obstacle_id)` from `{p}/obstacles/{map_id}/{obstacle_id}`.
pub fn parse_obstacle<'k>(key: &'k str, prefix: &str) -> Option<(&'k str, &'k str)> {
    let rest = key.strip_prefix(prefix)?.strip_prefix("/obstacles/")?;
    let mut it = rest.split('/');
    let (m, o) = (it.next()?, it.next()?);
    if it.next().is_some() || m.is_empty() || o.is_empty() {
        return None;
    }
    Some((m, o))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_contract() {
        assert_eq!(map("nomopp", "m1"), "nomopp/maps/m1");
        assert_eq!(obstacle("p", "m", "o"), "p/obstacles/m/o");
        assert_eq!(robot_state("nomopp", "r1"), "nomopp/robots/r1/state");
        assert_eq!(plan("nomopp", "r1"), "nomopp/plan/r1");
        assert_eq!(replan("nomopp", "r1"), "nomopp/robots/r1/replan");
        assert_eq!(alive_planner("nomopp", "a"), "nomopp/alive/planner/a");
    }

    #[test]
    fn chunks_parse_back() {
        assert_eq!(chunk_after("nomopp/plan/r7", "nomopp", "plan"), Some("r7"));
        assert_eq!(chunk_after("nomopp/robots/r7/state", "nomopp", "robots"), Some("r7"));
        assert_eq!(chunk_after("other/plan/r7", "nomopp", "plan"), None);
        assert_eq!(parse_obstacle("nomopp/obstacles/m/o1", "nomopp"), Some(("m", "o1")));
        assert_eq!(parse_obstacle("nomopp/obstacles/m", "nomopp"), None);
    }

    #[test]
    fn ids_refuse_wildcards_and_separators() {
        assert!(valid_id("robot-7_a.b"));
        for bad in ["", "a/b", "*", "a**", "$x", "a b", "@admin"] {
            assert!(!valid_id(bad), "{bad:?}");
        }
        assert!(!valid_id(&"x".repeat(MAX_ID_LEN + 1)));
    }
}
