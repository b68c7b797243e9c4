//! Fuzz-style properties of the network decoders: random bytes, and valid messages mutated
//! (bytes flipped, cut, spliced, numbers replaced by extreme ones), never panic; each
//! decoder returns a checked value or an `invalid_request` error.
use nomopp_proto::validate::{
    decode_map, decode_obstacle, decode_plan_request, decode_plan_request_ext, decode_robot_state, Limits, MAX_COORD_M,
};
use nomopp_proto::testkit::{self, apply, Mutation, Numbers};
use nomopp_proto::ErrorCode;
use proptest::prelude::*;

const MAP: &str = r#"{"width":3,"height":2,"resolution":0.5,"origin":{"x":-1,"y":2},"data":[0,0,100,-1,0,0]}"#;
const OBSTACLE: &str = r#"{"x":1.5,"y":-2,"radius":0.4,"vx":0.1,"vy":0,"stamp":12.5}"#;
const ROBOT: &str = r#"{"map_id":"m","pose":{"x":1,"y":2,"theta":3.5},"speed":0.4,"stamp":3,"plan_id":"p-1","session":"s"}"#;
const PLAN: &str = r#"{"map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":5,"y":2,"theta":1},"planner":"rrt","robot":{"radius":0.3,"min_turning_radius":1},"time_limit_s":1,"track":true,"reverse":{"enabled":false}}"#;

/// Every decoder on `bytes`: each must return, and every error must be `invalid_request`;
/// whatever is accepted must hold the checked invariants.
fn decode_all(bytes: &[u8]) {
    let l = Limits::default();
    match decode_map(bytes, &l) {
        Ok(m) => {
            assert_eq!(m.data.len() as u64, m.width as u64 * m.height as u64);
            assert!(m.resolution.is_finite() && m.resolution > 0.0);
            assert!(m.origin.x.abs() <= MAX_COORD_M && m.origin.y.abs() <= MAX_COORD_M);
            assert!(m.data.iter().all(|v| (-1..=100).contains(v)));
        }
        Err(e) => assert_eq!(e.code, ErrorCode::InvalidRequest),
    }
    match decode_obstacle(bytes, &l) {
        Ok(o) => assert!([o.x, o.y, o.radius, o.vx, o.vy, o.stamp].iter().all(|v| v.is_finite()) && o.radius > 0.0),
        Err(e) => assert_eq!(e.code, ErrorCode::InvalidRequest),
    }
    match decode_robot_state(bytes, &l) {
        Ok(s) => assert!(s.pose.theta > -std::f64::consts::PI && s.pose.theta <= std::f64::consts::PI && s.speed >= 0.0),
        Err(e) => assert_eq!(e.code, ErrorCode::InvalidRequest),
    }
    for r in [decode_plan_request(bytes, &l).map(|r| (r.start, r.goal)), decode_plan_request_ext(bytes, &l).map(|r| (r.base.start, r.base.goal))] {
        match r {
            Ok((s, g)) => assert!([s.x, s.y, s.theta, g.x, g.y, g.theta].iter().all(|v| v.is_finite())),
            Err(e) => assert_eq!(e.code, ErrorCode::InvalidRequest),
        }
    }
}

/// A mutation of a valid message, numbers replaced by extreme ones.
fn mutation() -> impl Strategy<Value = Mutation> {
    let extreme = prop_oneof![
        Just("1e300".to_string()),
        Just("-1e300".to_string()),
        Just("1e-300".to_string()),
        Just("1e308".to_string()),
        Just("1e999".to_string()),
        Just("-0".to_string()),
        Just("0".to_string()),
        Just("4294967296".to_string()),
        Just("18446744073709551616".to_string()),
        Just("-1".to_string()),
        Just("128".to_string()),
        Just("\"x\"".to_string()),
        Just("null".to_string()),
        Just("[]".to_string()),
        Just("{}".to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        any::<i64>().prop_map(|v| v.to_string()),
    ];
    testkit::mutation(extreme)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        decode_all(&bytes);
    }

    #[test]
    fn mutated_messages_never_panic(which in 0usize..4, ms in prop::collection::vec(mutation(), 1..4)) {
        let base = [MAP, OBSTACLE, ROBOT, PLAN][which];
        let mut text = base.to_string();
        for m in &ms {
            text = String::from_utf8_lossy(&apply(text.into_bytes(), m, Numbers::Json)).into_owned();
        }
        decode_all(text.as_bytes());
    }

    #[test]
    fn maps_with_any_numbers_are_checked(w in 0u32..6, h in 0u32..6, res in any::<f64>(), ox in any::<f64>(), oy in any::<f64>(), v in -2i32..102) {
        let data = vec![v; (w * h) as usize];
        let text = format!(r#"{{"width":{w},"height":{h},"resolution":{res:e},"origin":{{"x":{ox:e},"y":{oy:e}}},"data":{data:?}}}"#);
        decode_all(text.as_bytes());
    }
}

#[test]
fn the_unmutated_messages_decode() {
    let l = Limits::default();
    assert!(decode_map(MAP.as_bytes(), &l).is_ok());
    assert!(decode_obstacle(OBSTACLE.as_bytes(), &l).is_ok());
    assert!(decode_robot_state(ROBOT.as_bytes(), &l).is_ok());
    assert!(decode_plan_request_ext(PLAN.as_bytes(), &l).is_ok());
}
