//! NO-MOPP local replanning, the decision (paper section III.D.2-4, Algorithm 2): given a
//! tracked path, the robot's last state and what moves around it, is a collision predicted,
//! and if so: follow a repaired sub-path, wait, or stop.
//!
//! Pure and deterministic: every time is a world `stamp` passed in, nothing reads a clock,
//! and the sub-path search is handed in as a [`Repair`] so this module owns only the
//! decision. The steps, in the paper's order:
//! 1. **Sense** (III.D.3): only obstacles the robot's sensor sees count ([`Sensor::sees`]);
//!    other robots of the fleet are known through the service and always count.
//! 2. **Predict** (III.D.4, eqs. 7-10): the robot drives the rest of its path at its speed
//!    from its last state; each obstacle moves as predicted ([`predict::first_contact`],
//!    closed form). The earliest contact within `horizon_s` is the one acted on.
//! 3. **Decide**: no contact, nothing to do (a spurious replan is a defect). Contact and the
//!    obstacle at least `safety_distance_m` away (surface to surface): replan the sub-path
//!    from a point `lead` ahead of the robot to a rejoin point past the contact. Closer: wait
//!    until the conflict clears. Neither possible: stop.
//!
//! The sub-path search is a [`Repair`]: [`open_list::OpenListRepair`] (the paper's), and
//! [`window::WindowRepair`] (a local search). The service uses the window search: on the
//! case-study worlds the paper's repair found a detour in 8 of 25 dropped-box cases and
//! the window search in 25 of 25 (bench `repair`, docs/algorithms.md).
//!
//! # Layout
//! - [`types`]: what the decision takes and gives ([`ReplanParams`], [`Watched`], [`Mover`],
//!   [`Conflict`], [`Decision`]) and the [`Repair`] seam.
//! - [`conflict`]: predicted contacts ([`earliest_conflict`]) and their cheap first test
//!   ([`BroadPhase`]).
//! - [`wait`]: the wait search ([`wait_to_clear`]).
//! - [`decide`](mod@decide): the decision itself ([`decide()`]).
//! - [`open_list`], [`window`]: the two sub-path repairs.
pub mod conflict;
pub mod decide;
pub mod open_list;
pub mod types;
pub mod wait;
pub mod window;

pub use conflict::{earliest_conflict, BroadPhase};
pub use decide::decide;
pub use types::{Conflict, Coordination, Decision, Mover, Repair, RepairProblem, ReplanParams, Watched};
pub use wait::wait_to_clear;


#[cfg(test)]
mod tests;
