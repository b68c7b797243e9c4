//! The fleet's schedule: every tracked robot's plan as a timed itinerary (when it will be
//! where), and the priorities by which robots give way to each other.
//!
//! A robot's itinerary is made along its own path against the itineraries of the robots it
//! gives way to ([`time_along`]): a safe-interval search over the samples of its path
//! ([`sipp`]) places waits at safe points, where standing does not meet anyone who has the
//! right of way, and where the robot can come to rest given its speed and braking. It is
//! made again from every state the robot reports, so a robot that runs late (or early) is
//! re-timed, and the robots that give way to it adapt at their own next state.
//!
//! **Priorities** ([`Schedule::rank`]). First come, first served: a robot's rank is when its
//! current mission began (the first tracked plan to its current goal; a re-plan to the same
//! goal keeps it, so a robot never loses its place by being re-planned). A robot parked at
//! its goal is a fixed obstacle to everyone. A robot with no schedule because its own place
//! is about to be taken by one it gives way to (it cannot get out of the way in time) is
//! promoted just above that one ([`Schedule::promote`]); the other then waits for it.
//!
//! **Why waiting ends.** A scheduled wait is always on a robot of higher rank; ranks are a
//! total order, so the scheduled waits form no cycle, and the robot of highest rank among
//! those moving never waits on the schedule. Promotions only move a robot up past the
//! robot that blocks it, a bounded number of times per decision. Waits on robots that stand
//! where the schedule did not put them (held by an obstacle, or silent) are the only other
//! kind; a cycle of waits must contain one of those, and the tracker breaks it by promoting
//! the robot that stands in the way (`supervise`).
//!
//! # Layout
//! - [`intervals`]: when each sample of a path is taken by whom; safe intervals.
//! - [`sipp`]: the one-dimensional safe-interval search along a path.
//! - [`lanes`]: passing side by side, for robots that meet head-on.
pub mod intervals;
pub mod lanes;
pub mod sipp;

use crate::geom::Pose;
use crate::predict::{point_at_measured, Trajectory};
use intervals::{safe_intervals, taken_windows, Sample};
use sipp::{Drive, NoTiming, Start};
use std::collections::HashMap;

/// Longest gap between two samples of a path, metres: discs are grown by half of it, so the
/// sweep between samples is covered.
pub const MAX_STEP_M: f64 = 0.25;

/// How far along its path a robot is scheduled, metres (the rest is scheduled as it comes
/// nearer: the schedule is made again at every state).
pub const SCHEDULED_M: f64 = 80.0;

/// How the robot to be scheduled moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mover {
    /// Disc radius, metres.
    pub radius_m: f64,
    /// Separation kept from others, surface to surface, metres.
    pub margin_m: f64,
    /// Cruise speed, m/s.
    pub cruise_mps: f64,
    /// Speed now, m/s.
    pub speed_mps: f64,
    /// Braking (and speeding up), m/s².
    pub decel_mps2: f64,
    /// World seconds before a message decided now reaches the robot.
    pub lag_s: f64,
}

/// A wait of an itinerary, where and when.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedWait {
    /// Arc length along the path, metres.
    pub s: f64,
    /// Where.
    pub x: f64,
    /// Where.
    pub y: f64,
    /// From (world time).
    pub from_t: f64,
    /// Until (world time; departure).
    pub to_t: f64,
    /// Index (into the others given) of the one it waits for.
    pub for_other: Option<usize>,
    /// Where the robot would next have met it: the first sample after the wait that the
    /// other takes, and when it takes it.
    pub meet: Option<((f64, f64), f64)>,
    /// The id of the one it waits for, once the caller has named it.
    pub for_robot: Option<String>,
}

/// A robot's timed itinerary along its path.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    /// Where the robot is when (bare disc radius): parked at its last knot afterwards.
    pub trajectory: Trajectory,
    /// Its waits, in path order.
    pub waits: Vec<PlannedWait>,
}

/// Why a robot could not be scheduled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unscheduled {
    /// Its own place is taken (now, or before it can leave) by this other.
    InTheWay(Option<usize>),
    /// Its path is taken for good somewhere (one it gives way to parks on it), or no wait
    /// lets it through, by this other.
    Blocked(Option<usize>),
}

/// The samples of `path` from arc length `s0` on, at most [`MAX_STEP_M`] apart, for
/// [`SCHEDULED_M`] at most; and whether they run to the path's end.
pub fn samples_from(path: &[Pose], arc: &[f64], s0: f64) -> (Vec<Sample>, bool) {
    let end = arc.last().copied().unwrap_or(0.0);
    let stop = (s0 + SCHEDULED_M).min(end);
    let mut out = Vec::new();
    let mut push = |s: f64| {
        let (x, y, _) = point_at_measured(path, arc, s);
        out.push(Sample { s, x, y });
    };
    push(s0.min(end));
    let first = arc.partition_point(|a| *a <= s0 + 1e-9);
    let mut last_s = s0.min(end);
    for &a in arc.iter().skip(first) {
        let a = a.min(stop);
        while a - last_s > MAX_STEP_M {
            last_s += MAX_STEP_M;
            push(last_s);
        }
        if a > last_s + 1e-6 {
            push(a);
            last_s = a;
        }
        if a >= stop {
            break;
        }
    }
    (out, stop >= end - 1e-9)
}

/// The robot at arc length `s0` of `path` at world time `t0`, timed against `others` (the
/// itineraries of those it gives way to): its itinerary and waits.
///
/// # Errors
/// [`Unscheduled`] when no wait at a safe point lets it through.
pub fn time_along(path: &[Pose], arc: &[f64], s0: f64, t0: f64, me: &Mover, others: &[&Trajectory]) -> Result<Timed, Unscheduled> {
    let (samples, to_the_end) = samples_from(path, arc, s0);
    let reach = me.radius_m + me.margin_m + 0.5 * MAX_STEP_M;
    let taken = taken_windows(&samples, reach, others, t0, f64::INFINITY);
    let mut safe: Vec<Vec<intervals::Safe>> = taken.iter().map(|w| safe_intervals(w, t0)).collect();
    if !to_the_end {
        // Scheduled part of the way only: its last sample need not be free for ever.
        if let Some(last) = safe.last_mut() {
            if let Some(w) = last.iter_mut().last() {
                w.t1 = f64::INFINITY;
            }
        }
    }
    let arc_s: Vec<f64> = samples.iter().map(|s| s.s - samples[0].s).collect();
    let v = me.speed_mps.max(0.0);
    let decel = me.decel_mps2.max(crate::predict::MIN_BRAKE_DECEL_MPS2);
    let start = Start { t: t0, braking_s: crate::predict::stopping_distance(v, me.lag_s, decel) };
    let cruise = me.cruise_mps.max(0.05);
    let drive = Drive { speed_mps: cruise, stop_go_s: cruise / decel };
    let timing = sipp::schedule(&arc_s, &safe, start, drive).map_err(|e| match e {
        NoTiming::StartTaken { by } => Unscheduled::InTheWay(by),
        NoTiming::Blocked { by, .. } => Unscheduled::Blocked(by),
    })?;
    let mut knots: Vec<(f64, f64, f64)> = Vec::with_capacity(samples.len() + 2 * timing.waits.len());
    for (s, &(a, d)) in samples.iter().zip(&timing.at) {
        knots.push((a, s.x, s.y));
        if d > a {
            knots.push((d, s.x, s.y));
        }
    }
    let knots = simplify(knots);
    let trajectory = Trajectory::from_knots(knots, me.radius_m).unwrap_or_else(|| Trajectory::stationary(samples[0].x, samples[0].y, me.radius_m));
    let waits = timing
        .waits
        .iter()
        .map(|w| {
            let s = samples[w.sample];
            let meet = w.for_other.and_then(|o| {
                taken.iter().zip(&samples).skip(w.sample + 1).find_map(|(ws, sm)| ws.iter().find(|tw| tw.by == o && tw.t1 > w.from_t).map(|tw| ((sm.x, sm.y), tw.t0.max(w.from_t))))
            });
            PlannedWait { s: s.s, x: s.x, y: s.y, from_t: w.from_t, to_t: w.to_t, for_other: w.for_other, meet, for_robot: None }
        })
        .collect();
    Ok(Timed { trajectory, waits })
}

/// The stretch of `path` (arc lengths from `s0` on) where `other` comes within reach of
/// the robot (`radius + other.radius + margin`), from `t0` on; `None` if it never does.
pub fn met_stretch(path: &[Pose], arc: &[f64], s0: f64, t0: f64, me: &Mover, other: &Trajectory) -> Option<(f64, f64)> {
    let (samples, _) = samples_from(path, arc, s0);
    let reach = me.radius_m + me.margin_m + 0.5 * MAX_STEP_M;
    let taken = taken_windows(&samples, reach, &[other], t0, f64::INFINITY);
    let hit: Vec<f64> = samples.iter().zip(&taken).filter(|(_, w)| !w.is_empty()).map(|(s, _)| s.s).collect();
    Some((*hit.first()?, *hit.last()?))
}

/// Drops knots that lie on the straight, uniform motion between their neighbours (within
/// 1 cm and 10 ms), keeping every wait's two knots.
fn simplify(knots: Vec<(f64, f64, f64)>) -> Vec<(f64, f64, f64)> {
    if knots.len() <= 2 {
        return knots;
    }
    let mut out = vec![knots[0]];
    for i in 1..knots.len() - 1 {
        let (a, b, c) = (*out.last().unwrap_or(&knots[0]), knots[i], knots[i + 1]);
        let standing = (b.1 - a.1).abs() < 1e-9 && (b.2 - a.2).abs() < 1e-9 || (c.1 - b.1).abs() < 1e-9 && (c.2 - b.2).abs() < 1e-9;
        let span = c.0 - a.0;
        let w = if span > 0.0 { (b.0 - a.0) / span } else { 0.0 };
        let (px, py) = (a.1 + w * (c.1 - a.1), a.2 + w * (c.2 - a.2));
        if standing || (px - b.1).hypot(py - b.2) > 0.01 {
            out.push(b);
        }
    }
    out.push(knots[knots.len() - 1]);
    out
}

/// A robot's place in the schedule.
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    map_id: String,
    /// Lower ranks have the right of way.
    rank: f64,
    /// The goal of the mission the rank belongs to.
    goal: (f64, f64),
    /// Its itinerary (bare radius), and whether it came from a schedule (else it is the
    /// robot driving its path at constant speed: unscheduled).
    itinerary: Trajectory,
    scheduled: bool,
    /// Parked at its goal, or standing for good: a fixed obstacle to everyone.
    fixed: bool,
    waits: Vec<PlannedWait>,
    /// Robots this one was promoted above, with when.
    promoted_over: Vec<(String, f64)>,
}

/// Distance within which a new plan's goal continues the mission (and keeps its rank), m.
const SAME_GOAL_M: f64 = 1.0;

/// Every robot's itinerary and rank. See the module docs.
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    entries: HashMap<String, Entry>,
}

impl Schedule {
    /// Registers robot `id`'s plan to `goal` on `map_id` at service time `now_s`: a new
    /// mission gets rank `now_s` (first come, first served), a plan to the same goal keeps
    /// the rank it had. Its itinerary is `trajectory` until it is scheduled.
    pub fn mission(&mut self, id: &str, map_id: &str, goal: (f64, f64), now_s: f64, trajectory: Trajectory) {
        let kept = self.entries.get(id).filter(|e| e.map_id == map_id && (e.goal.0 - goal.0).hypot(e.goal.1 - goal.1) <= SAME_GOAL_M).map(|e| e.rank);
        let entry = Entry {
            map_id: map_id.to_string(),
            rank: kept.unwrap_or(now_s),
            goal,
            itinerary: trajectory,
            scheduled: false,
            fixed: false,
            waits: Vec::new(),
            promoted_over: Vec::new(),
        };
        self.entries.insert(id.to_string(), entry);
    }

    /// Forgets a robot.
    pub fn remove(&mut self, id: &str) {
        self.entries.remove(id);
    }

    /// Whether robot `id` is in the schedule.
    pub fn contains(&self, id: &str) -> bool {
        self.entries.contains_key(id)
    }

    /// Whether robot `id` stands for good (parked at its goal).
    pub fn is_fixed(&self, id: &str) -> bool {
        self.entries.get(id).is_some_and(|e| e.fixed)
    }

    /// Robot `id`'s rank (lower: the right of way), if scheduled.
    pub fn rank(&self, id: &str) -> Option<f64> {
        self.entries.get(id).map(|e| e.rank)
    }

    /// Whether `a` gives way to `b`: `b` is fixed (parked) and `a` not, or `a`'s rank is
    /// lower in priority (greater), ties by id.
    pub fn gives_way(&self, a: &str, b: &str) -> bool {
        match (self.entries.get(a), self.entries.get(b)) {
            (Some(ea), Some(eb)) => {
                if ea.fixed != eb.fixed {
                    return eb.fixed;
                }
                (ea.rank, a) > (eb.rank, b)
            }
            _ => false,
        }
    }

    /// The itineraries robot `id` gives way to on its map: `(robot id, itinerary)`, sorted
    /// by id.
    pub fn right_of_way(&self, id: &str) -> Vec<(&str, &Trajectory)> {
        let Some(me) = self.entries.get(id) else { return Vec::new() };
        let mut v: Vec<(&str, &Trajectory)> = self
            .entries
            .iter()
            .filter(|(other, e)| other.as_str() != id && e.map_id == me.map_id && self.gives_way(id, other))
            .map(|(other, e)| (other.as_str(), &e.itinerary))
            .collect();
        v.sort_by(|a, b| a.0.cmp(b.0));
        v
    }

    /// Records robot `id`'s itinerary: `scheduled` when it came from [`time_along`], `fixed`
    /// when the robot stands for good (parked at its goal, or stopped).
    pub fn set(&mut self, id: &str, itinerary: Trajectory, waits: Vec<PlannedWait>, scheduled: bool, fixed: bool) {
        if let Some(e) = self.entries.get_mut(id) {
            e.itinerary = itinerary;
            e.waits = waits;
            e.scheduled = scheduled;
            e.fixed = fixed;
        }
    }

    /// Robot `id`'s itinerary and waits, if it is in the schedule.
    pub fn itinerary(&self, id: &str) -> Option<(&Trajectory, &[PlannedWait], bool)> {
        self.entries.get(id).map(|e| (&e.itinerary, e.waits.as_slice(), e.scheduled))
    }

    /// Promotes robot `id` just above `over` (it goes first), at service time `now_s`.
    /// Refused (false) when `over` was promoted above `id` within `cooldown_s`: two robots
    /// that block each other both ways are not swapped back and forth.
    pub fn promote(&mut self, id: &str, over: &str, now_s: f64, cooldown_s: f64) -> bool {
        let Some(other) = self.entries.get(over) else { return false };
        if other.promoted_over.iter().any(|(r, at)| r == id && now_s - at < cooldown_s) {
            return false;
        }
        let rank = other.rank - 1e-6;
        let Some(e) = self.entries.get_mut(id) else { return false };
        e.rank = e.rank.min(rank);
        e.promoted_over.retain(|(_, at)| now_s - at < cooldown_s);
        e.promoted_over.push((over.to_string(), now_s));
        true
    }

    /// Promotes robot `id` above every robot in `others` (a waiting cycle is broken by the
    /// one standing in the way going first).
    pub fn promote_above_all(&mut self, id: &str, others: &[String]) {
        let top = others.iter().filter_map(|o| self.entries.get(o)).map(|e| e.rank).fold(f64::INFINITY, f64::min);
        if let Some(e) = self.entries.get_mut(id) {
            if top.is_finite() {
                e.rank = e.rank.min(top - 1e-6);
            }
        }
    }

    /// The maps robots are scheduled on, sorted.
    pub fn maps(&self) -> Vec<String> {
        let mut v: Vec<String> = self.entries.values().map(|e| e.map_id.clone()).collect();
        v.sort();
        v.dedup();
        v
    }

    /// The robots on `map_id` in priority order (the first has the right of way over all).
    pub fn priority_order(&self, map_id: &str) -> Vec<&str> {
        let mut v: Vec<(&str, &Entry)> = self.entries.iter().filter(|(_, e)| e.map_id == map_id).map(|(k, e)| (k.as_str(), e)).collect();
        v.sort_by(|a, b| (!a.1.fixed, a.1.rank, a.0).partial_cmp(&(!b.1.fixed, b.1.rank, b.0)).unwrap_or(std::cmp::Ordering::Equal));
        v.into_iter().map(|(k, _)| k).collect()
    }

    /// The robots on `map_id` with their itineraries and waits, sorted by id.
    pub fn on_map(&self, map_id: &str) -> Vec<(&str, &Trajectory, &[PlannedWait], bool)> {
        let mut v: Vec<_> = self
            .entries
            .iter()
            .filter(|(_, e)| e.map_id == map_id)
            .map(|(id, e)| (id.as_str(), &e.itinerary, e.waits.as_slice(), e.scheduled))
            .collect();
        v.sort_by(|a, b| a.0.cmp(b.0));
        v
    }
}

#[cfg(test)]
pub(crate) mod tests;
