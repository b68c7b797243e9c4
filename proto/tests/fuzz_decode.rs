//! Fuzz-style properties of the network decoders: random bytes, and valid messages mutated
//! (bytes flipped, cut, spliced, numbers replaced by extreme ones), never panic; each
//! decoder returns a checked value or an `invalid_request` error.
use nomopp_proto::validate::{
    decode_map, decode_obstacle, decode_plan_request, decode_plan_request_ext, decode_robot_state, Limits, MAX_COORD_M,
};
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

/// A mutation of a valid message.
#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Cut(usize),
    Insert(usize, Vec<u8>),
    Remove(usize, usize),
    /// Replace the n-th number with this text.
    Number(usize, String),
}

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
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        any::<usize>().prop_map(Mutation::Cut),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8)).prop_map(|(i, v)| Mutation::Insert(i, v)),
        (any::<usize>(), 1usize..6).prop_map(|(i, n)| Mutation::Remove(i, n)),
        (any::<usize>(), extreme).prop_map(|(i, s)| Mutation::Number(i, s)),
    ]
}

fn apply(base: &str, m: &Mutation) -> Vec<u8> {
    let mut b = base.as_bytes().to_vec();
    let n = b.len();
    if n == 0 {
        // Mutations compose: an earlier cut may have left nothing to index into.
        return match m {
            Mutation::Insert(_, v) => v.clone(),
            _ => b,
        };
    }
    match m {
        Mutation::Flip(i, x) => b[i % n] ^= x | 1,
        Mutation::Cut(i) => b.truncate(i % n),
        Mutation::Insert(i, v) => {
            let at = i % (n + 1);
            b.splice(at..at, v.iter().copied());
        }
        Mutation::Remove(i, k) => {
            let at = i % n;
            b.drain(at..(at + k).min(n));
        }
        Mutation::Number(i, s) => {
            // The byte ranges of the numbers in the text.
            let mut spans = Vec::new();
            let mut j = 0;
            while j < n {
                if b[j] == b'-' || b[j].is_ascii_digit() {
                    let st = j;
                    j += 1;
                    while j < n && (b[j].is_ascii_digit() || b".eE+-".contains(&b[j])) {
                        j += 1;
                    }
                    spans.push((st, j));
                } else {
                    j += 1;
                }
            }
            if !spans.is_empty() {
                let (st, en) = spans[i % spans.len()];
                b.splice(st..en, s.bytes());
            }
        }
    }
    b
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
            text = String::from_utf8_lossy(&apply(&text, m)).into_owned();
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
