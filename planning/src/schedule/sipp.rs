//! Where along its path a robot waits: a safe-interval search (SIPP, Phillips and
//! Likhachev 2011) in one dimension, over the samples of a fixed path and the safe
//! intervals of each sample against the itineraries of the robots it gives way to.
//!
//! States are `(sample, safe interval)`; the robot drives from sample to sample at its
//! cruise speed, and may stand at a sample for as long as that sample's interval lasts. It
//! cannot stop at once: no wait is placed before the point where it would come to rest if
//! told now (`braking_s`), and a wait costs the time of braking and speeding up again
//! (`stop_go_s`). Moving from one sample to the next needs both free for the whole move, so
//! with samples at most `max_step` apart and discs grown by half of it the sweep between
//! them is covered. Earliest arrival is found by a forward pass over the samples (the
//! search graph is a DAG in the sample index). The goal is the last sample in an interval
//! that never ends: the robot parks there.
use super::intervals::Safe;

/// The robot's state when it is scheduled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// World time at sample 0 (where the robot is).
    pub t: f64,
    /// Arc length from sample 0 before which the robot cannot be at rest (it is moving and
    /// a message takes time to reach it): no wait is placed there.
    pub braking_s: f64,
}

/// How the robot drives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Cruise speed, m/s (positive).
    pub speed_mps: f64,
    /// Time a wait costs beyond standing: braking to rest and speeding up again, s.
    pub stop_go_s: f64,
}

/// A wait of the schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wait {
    /// The sample it stands at.
    pub sample: usize,
    /// From when (arrival at the sample).
    pub from_t: f64,
    /// Until when (departure, braking and speeding up included).
    pub to_t: f64,
    /// Who it waits for: the one whose window ends the free time of the next sample it
    /// could not enter, if known.
    pub for_other: Option<usize>,
}

/// A schedule: when the robot is at each sample, and its waits.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// `(arrival, departure)` at each sample (equal where it drives through).
    pub at: Vec<(f64, f64)>,
    /// The waits, in path order.
    pub waits: Vec<Wait>,
}

/// Why there is no schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoTiming {
    /// The robot's own place is taken now, or before it can leave it.
    StartTaken {
        /// By whom.
        by: Option<usize>,
    },
    /// The search got no further than this sample, whose free time was ended by `by`.
    Blocked {
        /// The furthest sample reached.
        sample: usize,
        /// Who ended its free time.
        by: Option<usize>,
    },
}

#[derive(Debug, Clone, Copy)]
struct Reached {
    arrive: f64,
    /// `(interval at the previous sample, when the robot set off from it)`.
    from: Option<(usize, f64)>,
}

/// The earliest-arrival schedule over `arc` (arc length of each sample from sample 0) with
/// `safe[i]` the safe intervals of sample `i`.
///
/// # Errors
/// [`NoTiming`] when no schedule reaches the last sample to park there.
pub fn schedule(arc: &[f64], safe: &[Vec<Safe>], start: Start, drive: Drive) -> Result<Timing, NoTiming> {
    let n = arc.len();
    if n == 0 || safe.len() != n {
        return Err(NoTiming::Blocked { sample: 0, by: None });
    }
    let speed = drive.speed_mps.max(1e-3);
    let mut reached: Vec<Vec<Option<Reached>>> = safe.iter().map(|v| vec![None; v.len()]).collect();
    let Some(k0) = safe[0].iter().position(|w| w.t0 <= start.t + 1e-9 && start.t < w.t1) else {
        return Err(NoTiming::StartTaken { by: None });
    };
    reached[0][k0] = Some(Reached { arrive: start.t, from: None });
    for i in 0..n - 1 {
        let dt = (arc[i + 1] - arc[i]).max(0.0) / speed;
        let may_wait = arc[i] >= start.braking_s - 1e-9;
        for k in 0..safe[i].len() {
            let Some(r) = reached[i][k] else { continue };
            let here = safe[i][k];
            for (k2, next) in safe[i + 1].iter().enumerate() {
                if next.t1 <= r.arrive {
                    continue;
                }
                let mut depart = r.arrive;
                if next.t0 > depart {
                    if !may_wait {
                        continue;
                    }
                    depart = next.t0;
                }
                let leave = if depart > r.arrive + 1e-9 { depart + drive.stop_go_s } else { depart };
                let arrive = leave + dt;
                // Both samples free for the whole move, and this one for the wait before it.
                if arrive >= here.t1 || arrive >= next.t1 {
                    continue;
                }
                if reached[i + 1][k2].is_none_or(|o| arrive < o.arrive) {
                    reached[i + 1][k2] = Some(Reached { arrive, from: Some((k, leave)) });
                }
            }
        }
    }
    let last = n - 1;
    let goal = (0..safe[last].len())
        .filter(|&k| safe[last][k].t1.is_infinite())
        .filter_map(|k| reached[last][k].map(|r| (k, r)))
        .min_by(|a, b| a.1.arrive.total_cmp(&b.1.arrive));
    let Some((k_goal, r_goal)) = goal else {
        // The furthest sample reached, and who ended the free time it was reached in.
        let i = (0..n).rev().find(|&i| reached[i].iter().any(Option::is_some)).unwrap_or(0);
        let own = reached[i].iter().zip(&safe[i]).filter(|(r, _)| r.is_some()).find_map(|(_, w)| w.blocked_by);
        let by = safe.get(i + 1).and_then(|next| next.iter().find_map(|w| w.blocked_by)).or(own);
        return Err(if i == 0 { NoTiming::StartTaken { by } } else { NoTiming::Blocked { sample: i, by } });
    };
    // Back from the goal: each sample's interval, arrival, and when the robot set off.
    let mut at = vec![(r_goal.arrive, r_goal.arrive); n];
    let mut interval = vec![k_goal; n];
    let mut cur = r_goal;
    let mut i = last;
    while let Some((kp, leave)) = cur.from {
        i -= 1;
        let Some(prev) = reached[i][kp] else { break };
        at[i] = (prev.arrive, leave);
        interval[i] = kp;
        cur = prev;
    }
    let waits = (0..n)
        .filter(|&i| at[i].1 > at[i].0 + 1e-9)
        .map(|i| {
            // Who it waits for: the one whose window, at the next sample, it waited out.
            let k2 = interval.get(i + 1).copied().unwrap_or(0);
            let for_other = if k2 > 0 { safe[i + 1][k2 - 1].blocked_by } else { None };
            Wait { sample: i, from_t: at[i].0, to_t: at[i].1, for_other }
        })
        .collect();
    Ok(Timing { at, waits })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::intervals::{safe_intervals, Taken};

    fn free(n: usize, t: f64) -> Vec<Vec<Safe>> {
        (0..n).map(|_| safe_intervals(&[], t)).collect()
    }

    fn arc(n: usize, step: f64) -> Vec<f64> {
        (0..n).map(|i| i as f64 * step).collect()
    }

    const DRIVE: Drive = Drive { speed_mps: 1.0, stop_go_s: 0.5 };

    #[test]
    fn a_free_path_is_driven_without_a_wait() {
        let t = schedule(&arc(11, 0.5), &free(11, 0.0), Start { t: 0.0, braking_s: 0.0 }, DRIVE).unwrap();
        assert!(t.waits.is_empty());
        assert!((t.at[10].0 - 5.0).abs() < 1e-9);
    }

    #[test]
    fn a_crossing_is_waited_out_before_it_at_the_last_safe_sample() {
        // Samples 6..=8 are taken from t = 2 to t = 9 by robot 0.
        let n = 13;
        let mut taken = vec![Vec::new(); n];
        for w in taken.iter_mut().take(9).skip(6) {
            w.push(Taken { t0: 2.0, t1: 9.0, by: 0 });
        }
        let safe: Vec<Vec<Safe>> = taken.iter().map(|w| safe_intervals(w, 0.0)).collect();
        let t = schedule(&arc(n, 0.5), &safe, Start { t: 0.0, braking_s: 0.0 }, DRIVE).unwrap();
        assert_eq!(t.waits.len(), 1, "{t:?}");
        let w = t.waits[0];
        assert_eq!(w.sample, 5, "it waits at the sample before the taken ones");
        assert!(w.to_t >= 9.0 && w.for_other == Some(0), "{w:?}");
        // Judged on the timing alone: never at a taken sample while it is taken.
        for i in 6..9 {
            let (a, d) = t.at[i];
            assert!(a >= 9.0 && d >= 9.0, "sample {i} at {a}..{d}");
        }
    }

    #[test]
    fn no_wait_is_placed_before_the_robot_can_stop() {
        // Sample 2 is taken from 1 to 3: a robot that cannot stop before 1.5 m must pass
        // before (it is there at 1.0: too late) or wait at 1.5 m, beyond sample 2: no schedule.
        let n = 8;
        let mut taken = vec![Vec::new(); n];
        taken[2].push(Taken { t0: 1.0, t1: 3.0, by: 4 });
        let safe: Vec<Vec<Safe>> = taken.iter().map(|w| safe_intervals(w, 0.0)).collect();
        let r = schedule(&arc(n, 0.5), &safe, Start { t: 0.0, braking_s: 1.5 }, DRIVE);
        assert_eq!(r, Err(NoTiming::Blocked { sample: 1, by: Some(4) }));
        // Able to stop at once, it waits at sample 1.
        let t = schedule(&arc(n, 0.5), &safe, Start { t: 0.0, braking_s: 0.0 }, DRIVE).unwrap();
        assert_eq!(t.waits.iter().map(|w| w.sample).collect::<Vec<_>>(), vec![1]);
    }

    #[test]
    fn a_goal_someone_parks_on_cannot_be_reached_after_them() {
        let n = 5;
        let mut taken = vec![Vec::new(); n];
        taken[4].push(Taken { t0: 1.0, t1: f64::INFINITY, by: 2 });
        let safe: Vec<Vec<Safe>> = taken.iter().map(|w| safe_intervals(w, 0.0)).collect();
        let r = schedule(&arc(n, 1.0), &safe, Start { t: 0.0, braking_s: 0.0 }, DRIVE);
        assert!(matches!(r, Err(NoTiming::Blocked { by: Some(2), .. })), "{r:?}");
    }

    #[test]
    fn the_robot_s_own_place_taken_now_is_no_schedule() {
        let n = 3;
        let mut taken = vec![Vec::new(); n];
        taken[0].push(Taken { t0: -1.0, t1: 2.0, by: 1 });
        let safe: Vec<Vec<Safe>> = taken.iter().map(|w| safe_intervals(w, 0.0)).collect();
        assert!(matches!(schedule(&arc(n, 1.0), &safe, Start { t: 0.0, braking_s: 0.0 }, DRIVE), Err(NoTiming::StartTaken { .. })));
    }
}
