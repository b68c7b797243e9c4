//! Random and mutated bytes never make the CDR decoder panic: every input is a message or
//! a `CdrError`.
use nomopp_ros2::cdr::{self, decode, encode};
use proptest::prelude::*;

const LIMIT: usize = 1 << 20;

fn decode_all(bytes: &[u8]) {
    let _ = decode::<cdr::OccupancyGrid>(bytes, LIMIT);
    let _ = decode::<cdr::Path>(bytes, LIMIT);
    let _ = decode::<cdr::SendGoalRequest>(bytes, LIMIT);
    let _ = decode::<cdr::SendGoalResponse>(bytes, LIMIT);
    let _ = decode::<cdr::GetResultRequest>(bytes, LIMIT);
    let _ = decode::<cdr::GetResultResponse>(bytes, LIMIT);
    let _ = decode::<cdr::CancelGoalRequest>(bytes, LIMIT);
    let _ = decode::<cdr::CancelGoalResponse>(bytes, LIMIT);
    let _ = decode::<cdr::GoalStatusArray>(bytes, LIMIT);
    let _ = decode::<cdr::FeedbackMessage>(bytes, LIMIT);
}

fn samples() -> Vec<Vec<u8>> {
    let mut goal = cdr::SendGoalRequest::default();
    goal.goal.planner_id = "hybrid_astar".into();
    goal.goal.goal.header.frame_id = "map".into();
    goal.goal.use_start = true;
    let grid = cdr::OccupancyGrid { data: vec![0, 100, -1, 50], header: cdr::Header { frame_id: "map".into(), ..Default::default() }, ..Default::default() };
    let mut result = cdr::GetResultResponse::default();
    result.result.path.poses = vec![cdr::PoseStamped::default(); 3];
    result.result.error_msg = "no_path: blocked".into();
    [encode(&goal), encode(&grid), encode(&result)].into_iter().filter_map(Result::ok).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(mut bytes in proptest::collection::vec(any::<u8>(), 0..512), le in any::<bool>()) {
        // Half the time behind a valid header, so that the bodies get decoded too.
        if le && bytes.len() >= 4 {
            bytes[..4].copy_from_slice(&cdr::CDR_LE_HEADER);
        }
        decode_all(&bytes);
    }

    #[test]
    fn mutated_messages_never_panic(
        which in 0usize..3,
        flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let mut bytes = samples()[which].clone();
        for (at, value) in flips {
            let i = at.index(bytes.len());
            bytes[i] = value;
        }
        if truncate {
            bytes.truncate(cut.index(bytes.len() + 1));
        }
        decode_all(&bytes);
    }
}

#[test]
fn lengths_that_lie_are_errors() {
    // A Path header whose frame id claims 2^32 - 1 bytes, and a poses count of 2^32 - 1.
    let mut bytes = cdr::CDR_LE_HEADER.to_vec();
    bytes.extend_from_slice(&[0; 8]);
    bytes.extend_from_slice(&u32::MAX.to_le_bytes());
    assert!(decode::<cdr::Path>(&bytes, LIMIT).is_err());
    let mut bytes = cdr::CDR_LE_HEADER.to_vec();
    bytes.extend_from_slice(&[0; 8]);
    bytes.extend_from_slice(&1u32.to_le_bytes());
    bytes.extend_from_slice(&[0; 4]);
    bytes.extend_from_slice(&u32::MAX.to_le_bytes());
    assert!(decode::<cdr::Path>(&bytes, LIMIT).is_err());
}
