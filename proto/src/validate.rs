//! Decoding at the boundary: size limits, finite numbers, ranges and angle wrapping.
//!
//! Every payload that arrives over the network goes through one of the `decode_*`
//! functions. Each returns either a value that the rest of the system may trust (finite
//! numbers, angles in (-pi, pi], sizes under [`Limits`]) or an `invalid_request` [`Error`]
//! whose message names the field.
use crate::error::Error;
use crate::msg::{
    ClearancePreference, GoalTolerance, Map, Obstacle, PlanRequest, PlanRequestExt, PlanResponseExt, PlannerKind, Pose, RobotState,
};
use serde::de::DeserializeOwned;
use std::f64::consts::PI;

/// Size limits on what arrives over the network. Defaults suit maps of up to 4000 x 4000
/// cells sent as JSON.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest payload accepted, bytes.
    pub max_payload_bytes: usize,
    /// Largest map, cells (`width * height`).
    pub max_map_cells: u64,
    /// Most obstacles held per map; updates for new obstacles beyond it are dropped.
    pub max_obstacles_per_map: usize,
    /// Longest path accepted or produced, poses.
    pub max_path_poses: usize,
    /// Most maps held at once.
    pub max_maps: usize,
    /// Most robots tracked at once.
    pub max_robots: usize,
}

impl Limits {
    /// The default [`Limits::max_payload_bytes`]: 64 MiB.
    pub const DEFAULT_MAX_PAYLOAD_BYTES: usize = 64 * 1024 * 1024;
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_payload_bytes: Self::DEFAULT_MAX_PAYLOAD_BYTES,
            max_map_cells: 16_000_000,
            max_obstacles_per_map: 4096,
            max_path_poses: 200_000,
            max_maps: 64,
            max_robots: 1024,
        }
    }
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w -= 2.0 * PI;
    }
    // rem_euclid maps -pi to pi already; keep pi, never -pi.
    if w <= -PI {
        w += 2.0 * PI;
    }
    w
}

fn finite(name: &str, v: f64) -> Result<f64, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::invalid(format!("{name} must be a finite number")))
    }
}

fn positive(name: &str, v: f64) -> Result<f64, Error> {
    finite(name, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(format!("{name} must be positive, got {v}")))
    }
}

fn non_negative(name: &str, v: f64) -> Result<f64, Error> {
    finite(name, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(format!("{name} must not be negative, got {v}")))
    }
}

fn check_id(name: &str, id: &str) -> Result<(), Error> {
    if crate::keys::valid_id(id) {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "{name} {id:?} is not a valid key chunk (1..={} bytes, no / * $ ? # @ or spaces)",
            crate::keys::MAX_ID_LEN
        )))
    }
}

/// Parses JSON under a byte limit. serde_json refuses NaN and infinity literals already;
/// numbers too large for f64 are refused as well.
pub fn decode_json<T: DeserializeOwned>(bytes: &[u8], limits: &Limits, what: &str) -> Result<T, Error> {
    if bytes.len() > limits.max_payload_bytes {
        return Err(Error::invalid(format!(
            "{what} payload is {} bytes, over the limit of {}",
            bytes.len(),
            limits.max_payload_bytes
        )));
    }
    serde_json::from_slice(bytes).map_err(|e| Error::invalid(format!("{what}: {e}")))
}

/// Checks a pose's numbers and wraps its angle.
pub fn check_pose(name: &str, p: Pose) -> Result<Pose, Error> {
    Ok(Pose {
        x: finite(&format!("{name}.x"), p.x)?,
        y: finite(&format!("{name}.y"), p.y)?,
        theta: wrap_angle(finite(&format!("{name}.theta"), p.theta)?),
    })
}

/// Smallest map resolution accepted, metres per cell.
pub const MIN_RESOLUTION_M: f64 = 1e-3;
/// Largest map resolution accepted, metres per cell.
pub const MAX_RESOLUTION_M: f64 = 100.0;
/// Largest `|x|` or `|y|` of any map corner, metres.
pub const MAX_COORD_M: f64 = 1e6;

/// Checks a map's geometry: resolution in [[`MIN_RESOLUTION_M`], [`MAX_RESOLUTION_M`]] and
/// the origin and far corner (`origin + size * resolution`) within [`MAX_COORD_M`] on both
/// axes. Maps outside these bounds are refused because every planner's cost (cells crossed
/// by a segment, poses along a curve, recursion of the segment check) grows with
/// extent / resolution: such numbers would exhaust the stack, memory or any time limit.
pub fn check_map_geometry(width: u64, height: u64, resolution: f64, origin: (f64, f64)) -> Result<(), Error> {
    finite("resolution", resolution)?;
    if !(MIN_RESOLUTION_M..=MAX_RESOLUTION_M).contains(&resolution) {
        return Err(Error::invalid(format!(
            "resolution {resolution} m is outside [{MIN_RESOLUTION_M}, {MAX_RESOLUTION_M}]"
        )));
    }
    for (name, o, n) in [("origin.x", origin.0, width), ("origin.y", origin.1, height)] {
        finite(name, o)?;
        let far = o + n as f64 * resolution;
        if o.abs() > MAX_COORD_M || far.abs() > MAX_COORD_M {
            return Err(Error::invalid(format!(
                "{name} {o} with {n} cells of {resolution} m reaches {far}: the map must lie within +-{MAX_COORD_M} m"
            )));
        }
    }
    Ok(())
}

/// Checks a map: data length matching `width * height` within [`Limits::max_map_cells`],
/// the geometry of [`check_map_geometry`], and values in -1..=100.
pub fn check_map(map: &Map, limits: &Limits) -> Result<(), Error> {
    if map.width == 0 || map.height == 0 {
        return Err(Error::invalid("map width and height must be at least 1"));
    }
    let cells = map.width as u64 * map.height as u64;
    if cells > limits.max_map_cells {
        return Err(Error::invalid(format!(
            "map has {cells} cells, over the limit of {}",
            limits.max_map_cells
        )));
    }
    positive("resolution", map.resolution)?;
    check_map_geometry(map.width as u64, map.height as u64, map.resolution, (map.origin.x, map.origin.y))?;
    if map.data.len() as u64 != cells {
        return Err(Error::invalid(format!(
            "map data has {} values, width*height is {cells}",
            map.data.len()
        )));
    }
    if let Some((i, v)) = map.data.iter().enumerate().find(|(_, v)| **v < -1 || **v > 100) {
        return Err(Error::invalid(format!("map data[{i}] = {v} is outside -1..=100")));
    }
    Ok(())
}

/// Decodes and checks a Map payload.
pub fn decode_map(bytes: &[u8], limits: &Limits) -> Result<Map, Error> {
    let map: Map = decode_json(bytes, limits, "Map")?;
    check_map(&map, limits)?;
    Ok(map)
}

/// Checks an obstacle's numbers: finite, radius positive.
pub fn check_obstacle(o: &Obstacle) -> Result<(), Error> {
    finite("x", o.x)?;
    finite("y", o.y)?;
    positive("radius", o.radius)?;
    finite("vx", o.vx)?;
    finite("vy", o.vy)?;
    finite("stamp", o.stamp)?;
    Ok(())
}

/// Decodes and checks an Obstacle payload.
pub fn decode_obstacle(bytes: &[u8], limits: &Limits) -> Result<Obstacle, Error> {
    let o: Obstacle = decode_json(bytes, limits, "Obstacle")?;
    check_obstacle(&o)?;
    Ok(o)
}

/// Decodes and checks a RobotState payload (angle wrapped).
pub fn decode_robot_state(bytes: &[u8], limits: &Limits) -> Result<RobotState, Error> {
    let mut s: RobotState = decode_json(bytes, limits, "RobotState")?;
    check_id("map_id", &s.map_id)?;
    s.pose = check_pose("pose", s.pose)?;
    non_negative("speed", s.speed)?;
    finite("stamp", s.stamp)?;
    Ok(s)
}

/// Checks a plan request's numbers and ids, wrapping its angles.
pub fn check_plan_request(mut r: PlanRequest) -> Result<PlanRequest, Error> {
    check_id("map_id", &r.map_id)?;
    r.start = check_pose("start", r.start)?;
    r.goal = check_pose("goal", r.goal)?;
    let p = &r.robot;
    if let Some(v) = p.radius {
        non_negative("robot.radius", v)?;
    }
    if let Some(v) = p.min_turning_radius {
        positive("robot.min_turning_radius", v)?;
    }
    if let Some(v) = p.speed {
        positive("robot.speed", v)?;
    }
    if let Some(v) = p.sensor_range {
        non_negative("robot.sensor_range", v)?;
    }
    if let Some(v) = p.fov_deg {
        positive("robot.fov_deg", v)?;
        if v > 360.0 {
            return Err(Error::invalid(format!("robot.fov_deg must be at most 360, got {v}")));
        }
    }
    if let Some(v) = r.time_limit_s {
        positive("time_limit_s", v)?;
    }
    Ok(r)
}

/// Decodes and checks a PlanRequest payload.
pub fn decode_plan_request(bytes: &[u8], limits: &Limits) -> Result<PlanRequest, Error> {
    check_plan_request(decode_json(bytes, limits, "PlanRequest")?)
}

/// Checks an extended plan request: the v1 part as [`check_plan_request`], then the
/// reverse options (penalty finite and at least 1, switch penalty finite and not negative;
/// reverse only with `hybrid_astar`), the goal tolerance (`xy_m` in 0..=100, `yaw_rad` in
/// 0..=pi) and the clearance preference (`weight` in 0..=100, `band_m` in (0, 10], only with
/// `hybrid_astar`).
pub fn check_plan_request_ext(mut r: PlanRequestExt) -> Result<PlanRequestExt, Error> {
    r.base = check_plan_request(r.base)?;
    if let Some(rev) = &r.reverse {
        if let Some(p) = rev.penalty {
            finite("reverse.penalty", p)?;
            if p < 1.0 {
                return Err(Error::invalid(format!("reverse.penalty must be at least 1, got {p}")));
            }
        }
        if let Some(p) = rev.switch_penalty_m {
            non_negative("reverse.switch_penalty_m", p)?;
        }
        if rev.enabled && r.base.planner != PlannerKind::HybridAstar {
            return Err(Error::invalid(format!(
                "reverse driving is only planned by hybrid_astar, not {}",
                r.base.planner
            )));
        }
    }
    if let Some(t) = &r.goal_tolerance {
        if let Some(v) = t.xy_m {
            non_negative("goal_tolerance.xy_m", v)?;
            if v > GoalTolerance::MAX_XY_M {
                return Err(Error::invalid(format!("goal_tolerance.xy_m must be at most {}, got {v}", GoalTolerance::MAX_XY_M)));
            }
        }
        if let Some(v) = t.yaw_rad {
            non_negative("goal_tolerance.yaw_rad", v)?;
            if v > std::f64::consts::PI {
                return Err(Error::invalid(format!("goal_tolerance.yaw_rad must be at most pi, got {v}")));
            }
        }
    }
    if let Some(c) = &r.clearance {
        if let Some(w) = c.weight {
            non_negative("clearance.weight", w)?;
            if w > ClearancePreference::MAX_WEIGHT {
                return Err(Error::invalid(format!("clearance.weight must be at most {}, got {w}", ClearancePreference::MAX_WEIGHT)));
            }
        }
        if let Some(b) = c.band_m {
            positive("clearance.band_m", b)?;
            if b > ClearancePreference::MAX_BAND_M {
                return Err(Error::invalid(format!("clearance.band_m must be at most {}, got {b}", ClearancePreference::MAX_BAND_M)));
            }
        }
        if r.base.planner != PlannerKind::HybridAstar {
            return Err(Error::invalid(format!("clearance is only planned by hybrid_astar, not {}", r.base.planner)));
        }
    }
    Ok(r)
}

/// Decodes and checks an extended PlanRequest payload.
pub fn decode_plan_request_ext(bytes: &[u8], limits: &Limits) -> Result<PlanRequestExt, Error> {
    check_plan_request_ext(decode_json(bytes, limits, "PlanRequest")?)
}

/// Checks an extended plan response (for clients): `directions`, when present, has one
/// entry per pose of the path.
pub fn check_plan_response_ext(r: &PlanResponseExt) -> Result<(), Error> {
    if let Some(d) = &r.directions {
        if d.len() != r.base.path.len() {
            return Err(Error::invalid(format!(
                "directions has {} entries for a path of {} poses",
                d.len(),
                r.base.path.len()
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorCode;

    #[test]
    fn reverse_options_are_checked() {
        let l = Limits::default();
        let base = r#""map_id":"m","start":{"x":1,"y":2,"theta":7},"goal":{"x":0,"y":0,"theta":0}"#;
        let ok = decode_plan_request_ext(format!("{{{base},\"reverse\":{{\"enabled\":true,\"penalty\":1.5}}}}").as_bytes(), &l).unwrap();
        assert!(ok.reverse.unwrap().enabled);
        assert!(ok.base.start.theta < PI, "the v1 part is checked (angle wrapped)");
        let low = decode_plan_request_ext(format!("{{{base},\"reverse\":{{\"enabled\":true,\"penalty\":0.5}}}}").as_bytes(), &l);
        assert!(low.unwrap_err().message.contains("reverse.penalty"));
        let neg = decode_plan_request_ext(format!("{{{base},\"reverse\":{{\"switch_penalty_m\":-1}}}}").as_bytes(), &l);
        assert!(neg.unwrap_err().message.contains("switch_penalty_m"));
        let astar = decode_plan_request_ext(format!("{{{base},\"planner\":\"astar\",\"reverse\":{{\"enabled\":true}}}}").as_bytes(), &l);
        assert!(astar.unwrap_err().message.contains("hybrid_astar"));
        // Disabled reverse options are fine with any planner.
        assert!(decode_plan_request_ext(format!("{{{base},\"planner\":\"astar\",\"reverse\":{{\"enabled\":false}}}}").as_bytes(), &l).is_ok());
    }

    #[test]
    fn goal_and_quality_options_are_checked() {
        use crate::msg::GoalHeading;
        let l = Limits::default();
        let base = r#""map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":0,"y":0,"theta":0}"#;
        let dec = |extra: &str| decode_plan_request_ext(format!("{{{base},{extra}}}").as_bytes(), &l);
        let ok = dec(r#""goal_tolerance":{"xy_m":0.25,"yaw_rad":0.1},"goal_heading":"any","best_effort":true,"smooth":false,"clearance":{}"#).unwrap();
        assert_eq!(ok.goal_heading, Some(GoalHeading::Any));
        assert!(ok.best_effort && !ok.smooth);
        assert_eq!(ok.clearance.unwrap().band_m(), ClearancePreference::DEFAULT_BAND_M);
        for (extra, field) in [
            (r#""goal_tolerance":{"xy_m":-0.1}"#, "goal_tolerance.xy_m"),
            (r#""goal_tolerance":{"xy_m":1000}"#, "goal_tolerance.xy_m"),
            (r#""goal_tolerance":{"yaw_rad":4}"#, "goal_tolerance.yaw_rad"),
            (r#""goal_tolerance":{"yaw_rad":-1}"#, "goal_tolerance.yaw_rad"),
            (r#""clearance":{"weight":-1}"#, "clearance.weight"),
            (r#""clearance":{"weight":1000}"#, "clearance.weight"),
            (r#""clearance":{"band_m":0}"#, "clearance.band_m"),
            (r#""clearance":{"band_m":11}"#, "clearance.band_m"),
            (r#""planner":"rrt","clearance":{}"#, "hybrid_astar"),
            (r#""goal_heading":"backwards""#, "PlanRequest"),
            (r#""best_effort":"yes""#, "PlanRequest"),
            (r#""smooth":1"#, "PlanRequest"),
        ] {
            let e = dec(extra).unwrap_err();
            assert_eq!(e.code, ErrorCode::InvalidRequest, "{extra}");
            assert!(e.message.contains(field), "{extra}: {}", e.message);
        }
        // NaN cannot be written in JSON; 1e999 decodes as infinity and is refused.
        assert!(dec(r#""goal_tolerance":{"xy_m":1e999}"#).is_err());
    }

    #[test]
    fn response_directions_match_the_path() {
        use crate::msg::{Direction, PlanResponse};
        let mut r = PlanResponseExt {
            base: PlanResponse {
                plan_id: "p".into(),
                robot_id: "r".into(),
                map_id: "m".into(),
                planner: "hybrid_astar".into(),
                path: vec![Pose::new(0.0, 0.0, 0.0); 3],
                length: 0.0,
                planning_time_s: 0.0,
                expansions: 0,
            },
            directions: Some(vec![Direction::Forward; 3]),
            partial: false,
        };
        assert!(check_plan_response_ext(&r).is_ok());
        r.directions = Some(vec![Direction::Reverse; 2]);
        assert!(check_plan_response_ext(&r).unwrap_err().message.contains("3 poses"));
    }

    #[test]
    fn angles_wrap_into_the_half_open_interval() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert_eq!(wrap_angle(0.25), 0.25);
        for k in -20..20 {
            let w = wrap_angle(k as f64 * 0.7);
            assert!(w > -PI && w <= PI);
        }
    }

    #[test]
    fn bad_requests_name_the_field() {
        let l = Limits::default();
        let e = decode_plan_request(br#"{"map_id":"m","start":{"x":1,"y":2},"goal":{"x":0,"y":0,"theta":0}}"#, &l)
            .unwrap_err();
        assert_eq!(e.code, ErrorCode::InvalidRequest);
        assert!(e.message.contains("theta"), "{}", e.message);
        let e = decode_plan_request(
            br#"{"map_id":"m","start":{"x":1e999,"y":2,"theta":0},"goal":{"x":0,"y":0,"theta":0}}"#,
            &l,
        )
        .unwrap_err();
        assert_eq!(e.code, ErrorCode::InvalidRequest);
        let e = decode_plan_request(
            br#"{"map_id":"m/x","start":{"x":1,"y":2,"theta":0},"goal":{"x":0,"y":0,"theta":0}}"#,
            &l,
        )
        .unwrap_err();
        assert!(e.message.contains("map_id"));
        let e = decode_plan_request(
            br#"{"map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":0,"y":0,"theta":0},"robot":{"radius":-1}}"#,
            &l,
        )
        .unwrap_err();
        assert!(e.message.contains("robot.radius"));
    }

    #[test]
    fn oversized_payloads_are_refused_before_parsing() {
        let l = Limits { max_payload_bytes: 10, ..Limits::default() };
        let e = decode_map(b"{\"width\": 1000000000000}", &l).unwrap_err();
        assert!(e.message.contains("over the limit"));
    }

    #[test]
    fn maps_must_be_consistent() {
        let l = Limits::default();
        let ok = br#"{"width":2,"height":1,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0,100]}"#;
        assert!(decode_map(ok, &l).is_ok());
        let short = br#"{"width":2,"height":2,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0,100]}"#;
        assert!(decode_map(short, &l).unwrap_err().message.contains("width*height"));
        let badv = br#"{"width":2,"height":1,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0,101]}"#;
        assert!(decode_map(badv, &l).unwrap_err().message.contains("data[1]"));
        let badr = br#"{"width":2,"height":1,"resolution":0,"origin":{"x":0,"y":0},"data":[0,1]}"#;
        assert!(decode_map(badr, &l).unwrap_err().message.contains("resolution"));
        let big = Limits { max_map_cells: 1, ..l };
        assert!(decode_map(ok, &big).unwrap_err().message.contains("cells"));
    }

    #[test]
    fn absurd_map_numbers_are_refused() {
        let l = Limits::default();
        let map = |res: &str, ox: &str| format!(r#"{{"width":2,"height":1,"resolution":{res},"origin":{{"x":{ox},"y":0}},"data":[0,0]}}"#);
        for (res, ox, field) in [
            ("1e300", "0", "resolution"),
            ("1e-300", "0", "resolution"),
            ("0.0009", "0", "resolution"),
            ("100.5", "0", "resolution"),
            ("1", "1e308", "origin.x"),
            ("1", "-1000001", "origin.x"),
            ("100", "999900", "origin.x"),
        ] {
            let e = decode_map(map(res, ox).as_bytes(), &l).unwrap_err();
            assert_eq!(e.code, ErrorCode::InvalidRequest);
            assert!(e.message.contains(field), "{res} {ox}: {}", e.message);
        }
        for (res, ox) in [("0.001", "0"), ("100", "-1000000"), ("1", "999998")] {
            assert!(decode_map(map(res, ox).as_bytes(), &l).is_ok(), "{res} {ox}");
        }
        let tall = r#"{"width":1,"height":3,"resolution":1,"origin":{"x":0,"y":999998},"data":[0,0,0]}"#;
        assert!(decode_map(tall.as_bytes(), &l).unwrap_err().message.contains("origin.y"));
    }
}
