//! Plan queries on `{p}/plan/{robot_id}`: admission, decoding, the map lookup, planning on
//! the pool, the reply and the tracked-plan registry.
//!
//! The queryable loop calls [`on_query`] for each query. It does the cheap checks inline
//! (robot id, admission, payload size) and, for payloads under [`INLINE_DECODE_BYTES`],
//! decodes the request and takes the map's current `Arc<MapVersion>` right there: a request
//! is planned on the version that was current when it arrived, even if the map is replaced
//! while it waits or runs. Everything else goes to a task that ends with exactly one reply:
//! `reply` with a PlanResponse, or `reply_err` with an Error. The one exception is a shard
//! ([`Settings::maps`]) given a request for a map it does not serve: that query ends with
//! no reply, so the shard that serves the map answers alone.
use super::ingest::MapLoader;
use super::settings::Settings;
use super::stats::{Refusal, ServiceStats};
use super::workers::{Admitted, JobError, Pool};
use super::world::{MapVersion, Refused, TrackTicket, TrackedPlan, World};
use nomopp_planning::collision::Env;
use nomopp_planning::grid::blockers::{self, StandingDisc};
use nomopp_planning::search::{planner_for_request, Budget, PlanOptions, Problem, RobotModel};
use nomopp_planning::supervise::movers::yields_to;
use nomopp_proto::msg::{PlanRequestExt, PlanResponse, PlanResponseExt, RobotParams};
use nomopp_proto::{keys, validate, Error, ErrorCode};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;
use zenoh::bytes::Encoding;
use zenoh::query::Query;
use zenoh::Session;

/// Requests at most this big are decoded inline in the queryable loop; bigger ones on a
/// blocking thread.
pub const INLINE_DECODE_BYTES: usize = 64 * 1024;

/// What every plan task shares.
#[derive(Debug)]
pub(crate) struct PlanContext {
    pub(crate) world: Arc<World>,
    pub(crate) settings: Arc<Settings>,
    pub(crate) session: Session,
    pub(crate) loader: MapLoader,
    next_plan: AtomicU64,
}

impl PlanContext {
    pub(crate) fn new(world: Arc<World>, settings: Arc<Settings>, session: Session, loader: MapLoader) -> Self {
        PlanContext { world, settings, session, loader, next_plan: AtomicU64::new(1) }
    }

    fn next_plan_id(&self) -> String {
        format!("{}-{}", self.settings.instance, self.next_plan.fetch_add(1, Ordering::Relaxed))
    }
}

/// A request as far as the loop got with it.
enum Pending {
    /// Decoded, with the map looked up at arrival (`None`: not held then).
    Decoded(PlanRequestExt, Option<Arc<MapVersion>>),
    /// Too big to decode inline.
    Raw(Vec<u8>),
}

/// Answers `query` with `e` (counted by its code).
async fn send_err(stats: &ServiceStats, query: &Query, e: &Error) {
    stats.plans.failed(e.code.as_str());
    if let Err(err) = query.reply_err(e.to_json()).encoding(Encoding::APPLICATION_JSON).await {
        tracing::warn!(key = %query.key_expr(), error = %err, "reply_err failed");
    }
}

/// Answers `query` with `e` from a task of its own (the loop never awaits a send). `hold`
/// keeps the admission (and so a drain on shutdown waits for this reply).
fn reject_holding(ctx: &PlanContext, query: Query, e: Error, hold: Option<Admitted>) {
    tracing::debug!(key = %query.key_expr(), code = %e.code, message = %e.message, "plan query refused");
    let stats = ctx.world.stats().clone();
    tokio::spawn(async move {
        send_err(&stats, &query, &e).await;
        drop(hold);
    });
}

fn reject(ctx: &PlanContext, query: Query, e: Error) {
    reject_holding(ctx, query, e, None)
}

/// Handles one query of the plan queryable. Never blocks: the work goes to a spawned task.
pub(crate) fn on_query(ctx: &Arc<PlanContext>, pool: &Pool, query: Query) {
    let key = query.key_expr().as_str().to_string();
    let robot_id = match keys::chunk_after(&key, &ctx.settings.prefix, "plan") {
        Some(r) if keys::valid_id(r) && key.len() == ctx.settings.prefix.len() + "/plan/".len() + r.len() => {
            r.to_string()
        }
        _ => return reject(ctx, query, Error::invalid(format!("key {key} does not end in a valid robot id"))),
    };
    let Some(admitted) = pool.try_admit() else {
        let e = Error::new(
            ErrorCode::Overloaded,
            format!(
                "{} plans admitted ({} workers, queue depth {}): retry later",
                ctx.settings.workers + ctx.settings.queue_depth,
                ctx.settings.workers,
                ctx.settings.queue_depth
            ),
        );
        return reject(ctx, query, e);
    };
    let limits = ctx.world.limits();
    let body = match query.payload() {
        None => Err(Error::invalid("a plan query needs a PlanRequest payload")),
        Some(p) if p.len() > limits.max_payload_bytes => Err(Error::invalid(format!(
            "PlanRequest payload is {} bytes, over the limit of {}",
            p.len(),
            limits.max_payload_bytes
        ))),
        Some(p) if p.len() <= INLINE_DECODE_BYTES => {
            let bytes = p.to_bytes();
            let decoded = validate::decode_plan_request_ext(&bytes, limits);
            decoded.map(|req| {
                let map = ctx.world.map(&req.base.map_id);
                Pending::Decoded(req, map)
            })
        }
        Some(p) => Ok(Pending::Raw(p.to_bytes().into_owned())),
    };
    let pending = match body {
        Ok(p) => p,
        Err(e) => return reject_holding(ctx, query, e, Some(admitted)),
    };
    if let Pending::Decoded(req, _) = &pending {
        if !ctx.settings.serves(&req.base.map_id) {
            // Another shard's map: end the query without a reply (module docs of `service`).
            tracing::trace!(key, map_id = req.base.map_id, "plan query for a map this shard does not serve: left to the others");
            return;
        }
    }
    // Numbered here, in the order queries arrive: the tasks below may run in any order.
    let ticket = ctx.world.number_request();
    let ctx = ctx.clone();
    tokio::spawn(async move {
        let started = Instant::now();
        let outcome = serve(&ctx, &admitted, robot_id, pending, ticket).await;
        // The admission slot is freed only once the answer is on its way.
        match outcome {
            Ok(None) => tracing::trace!(key = %query.key_expr(), "plan query for a map this shard does not serve: left to the others"),
            Ok(Some(resp)) => {
                ctx.world.stats().plans.answered();
                let body = serde_json::to_vec(&resp).unwrap_or_default();
                if let Err(err) = query.reply(query.key_expr().clone(), body).encoding(Encoding::APPLICATION_JSON).await {
                    tracing::warn!(key = %query.key_expr(), error = %err, "reply failed");
                }
                tracing::debug!(plan_id = resp.base.plan_id, robot_id = resp.base.robot_id, planning_time_s = resp.base.planning_time_s,
                    total_s = started.elapsed().as_secs_f64(), "plan answered");
            }
            Err(e) => {
                if e.code == ErrorCode::Internal {
                    tracing::error!(key = %query.key_expr(), message = %e.message, "plan failed inside the service");
                } else {
                    tracing::debug!(key = %query.key_expr(), code = %e.code, message = %e.message, "plan failed");
                }
                send_err(ctx.world.stats(), &query, &e).await;
            }
        }
        drop(query);
        drop(admitted);
    });
}

/// What `robot_id` plans around with `avoid_standing`: the other robots on `map_id` whose
/// latest state stands (radius from their tracked plan's request, else the default) and
/// the obstacles that stand, each grown by [`blockers::MARGIN_M`]. A disc the robot's goal
/// disc touches is left out; so is one its start disc touches, except a robot it yields
/// to, whose disc is kept with the start disc carved out of it (the second value, when one
/// is): `planning::grid::blockers`. The third value names those robots: the plan backs away
/// from them, and they are told so through its [`TrackedPlan::backs_off_from`].
fn standing_discs(world: &World, map_id: &str, robot_id: &str, problem: &Problem) -> (Vec<StandingDisc>, Option<StandingDisc>, Vec<String>) {
    let (start, goal, r) = (problem.start, problem.goal, problem.robot.radius_m);
    let mut backs_off_from = Vec::new();
    let robots: Vec<StandingDisc> = world
        .robot_states()
        .into_iter()
        .filter(|(id, s)| id != robot_id && s.map_id == map_id && s.speed.abs() < blockers::STANDING_SPEED_MPS)
        .filter_map(|(id, s)| {
            let radius = world.tracked_plan(&id).map_or(RobotParams::DEFAULT_RADIUS_M, |p| p.robot.radius_m());
            let disc = StandingDisc { x: s.pose.x, y: s.pose.y, radius: radius + blockers::MARGIN_M };
            if !disc.touches(start.x, start.y, r) {
                Some(disc)
            } else if yields_to(robot_id, &id) {
                backs_off_from.push(id);
                Some(disc)
            } else {
                None
            }
        })
        .collect();
    let obstacles = world
        .obstacles(map_id)
        .into_iter()
        .filter(|(_, o)| o.vx.hypot(o.vy) < blockers::STANDING_SPEED_MPS)
        .map(|(_, o)| StandingDisc { x: o.x, y: o.y, radius: o.radius + blockers::MARGIN_M })
        .filter(|d| !d.touches(start.x, start.y, r));
    let discs = robots.into_iter().chain(obstacles).filter(|d| !d.touches(goal.x, goal.y, r)).collect();
    let carve = (!backs_off_from.is_empty()).then_some(StandingDisc { x: start.x, y: start.y, radius: r });
    (discs, carve, backs_off_from)
}

/// Plans one request; `Ok(None)` when it names a map this shard does not serve.
async fn serve(ctx: &PlanContext, admitted: &Admitted, robot_id: String, pending: Pending, ticket: TrackTicket) -> Result<Option<PlanResponseExt>, Error> {
    let (ext, map) = match pending {
        Pending::Decoded(ext, map) => (ext, map),
        Pending::Raw(bytes) => {
            let limits = *ctx.world.limits();
            let ext = tokio::task::spawn_blocking(move || {
                validate::decode_plan_request_ext(&bytes, &limits)
            })
            .await
            .map_err(|e| Error::new(ErrorCode::Internal, format!("request decoding failed: {e}")))??;
            if !ctx.settings.serves(&ext.base.map_id) {
                return Ok(None);
            }
            let map = ctx.world.map(&ext.base.map_id);
            (ext, map)
        }
    };
    let planner = planner_for_request(&ext).map_err(|e| e.to_wire())?;
    // An answer is tracked only if it is to the robot's last question.
    let ticket = ext.base.track.then(|| {
        ctx.world.ask_to_track(&robot_id, ticket);
        ticket
    });
    let options = PlanOptions::from_request(&ext);
    let avoid_standing = ext.avoid_standing;
    let req = ext.base;
    let map = match map {
        Some(m) => m,
        None => {
            // Not held: ask the map's publisher (late-joiner queryable) once before giving up.
            ctx.loader.fetch_missing(&ctx.session, &req.map_id).await;
            ctx.world.map(&req.map_id).ok_or_else(|| {
                Error::new(ErrorCode::UnknownMap, format!("map {:?} is not held by this planner", req.map_id))
            })?
        }
    };
    let limit_s = ctx.settings.time_limit_for(req.time_limit_s);
    let problem = Problem {
        start: req.start,
        goal: req.goal,
        robot: RobotModel {
            radius_m: req.robot.radius_m(),
            min_turning_radius_m: req.robot.min_turning_radius_m(),
        },
    };
    let cancel = admitted.cancel_flag();
    let allow_unknown = req.allow_unknown;
    let job_map = map.clone();
    let (standing, keep_free, backs_off_from) =
        if avoid_standing { standing_discs(&ctx.world, &req.map_id, &robot_id, &problem) } else { (Vec::new(), None, Vec::new()) };
    let (result, planning_time_s) = admitted
        .run(move || {
            let base = job_map.env_for(allow_unknown);
            let around;
            let env = if standing.is_empty() {
                base
            } else {
                around = Env::new(Arc::new(blockers::with_standing(base.grid(), &standing, keep_free)), allow_unknown);
                &around
            };
            let budget = Budget::with_time_limit(limit_s).with_cancel(cancel);
            let t0 = Instant::now();
            let r = planner.plan_with(&problem, env, &budget, &options);
            (r, t0.elapsed().as_secs_f64())
        })
        .await
        .map_err(|e| match e {
            JobError::Panicked(m) => Error::new(ErrorCode::Internal, format!("planner panicked: {m}")),
            JobError::Closed => Error::new(ErrorCode::Internal, "planning pool closed"),
            JobError::Abandoned => Error::new(ErrorCode::Timeout, JobError::Abandoned.to_string()),
        })?;
    let sol = result.map_err(|e| e.to_wire())?;
    let max_poses = ctx.world.limits().max_path_poses;
    if sol.path.len() > max_poses {
        return Err(Error::new(
            ErrorCode::NoPath,
            format!("the path found has {} poses, over the limit of {max_poses}", sol.path.len()),
        ));
    }
    if sol.path.is_empty() {
        return Err(Error::new(ErrorCode::Internal, "planner returned an empty path"));
    }
    let plan_id = ctx.next_plan_id();
    // A partial path ends short of the goal: nothing for local replanning to follow.
    if let Some(ticket) = ticket.filter(|_| !sol.partial) {
        let tracked = TrackedPlan {
            plan_id: plan_id.clone(),
            robot_id: robot_id.clone(),
            map_id: req.map_id.clone(),
            map_version: map.version,
            planner: req.planner,
            path: Arc::new(sol.path.clone()),
            robot: req.robot,
            allow_unknown,
            stamp: ctx.world.robot_state(&robot_id).map(|s| s.stamp),
            directions: sol.directions.clone().map(Arc::new),
            backs_off_from,
        };
        match ctx.world.track_answer(tracked, ticket) {
            Ok(()) => {}
            Err(Refused::Superseded) => {
                // Answered (the querier may still be waiting), but the robot asked again since.
                let what = format!("robot {robot_id:?} plan {plan_id:?}");
                ctx.world.stats().refusals.refuse(Refusal::Superseded, &what, "the robot asked for a newer tracked plan meanwhile; answered, not tracked");
            }
            Err(reason) => tracing::warn!(robot_id, plan_id, %reason, "plan answered but not tracked"),
        }
    }
    Ok(Some(PlanResponseExt {
        base: PlanResponse {
            plan_id,
            robot_id,
            map_id: req.map_id,
            planner: req.planner.as_str().to_string(),
            path: sol.path,
            length: sol.length_m,
            planning_time_s,
            expansions: sol.expansions,
        },
        directions: sol.directions,
        partial: sol.partial,
    }))
}
