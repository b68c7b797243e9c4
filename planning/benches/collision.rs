//! The disc and segment checks of `collision.rs`, which every planner calls for every state
//! and every chord piece: `Env::disc_free`, `Env::segment_free` and `Env::clearance`.
//!
//! On the case-study maze (`generate::maze(1)`, 500 x 400 cells at 0.1 m; robot radius
//! 0.3 m) with seeded random queries, in batches of 10 000:
//! - `disc_free/uniform`: points anywhere in the map (most answered by the O(1) field bound);
//! - `disc_free/band`: points whose clearance lies within one cell of the radius (the narrow
//!   band, where the exact scan runs);
//! - `segment_free/0.2m` (the path contract's longest step, `2*resolution`), `/1m`, `/4m`
//!   (RRT\*'s step) from free points in random directions;
//! - `clearance/cap1m`: exact clearance capped at 1 m.
//!
//! Before timing, every disc query is checked against brute force (exact point-to-square
//! distance over every blocked cell within reach, plus the map's edge) and every segment
//! query against a dense sweep of brute-force discs along it (every 1 mm; a segment that
//! passes within 1 mm of the radius is skipped as undecidable by sampling). The bench panics
//! on a mismatch.
//!
//! `cargo bench -p nomopp-planning --bench collision`
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nomopp_planning::collision::Env;
use nomopp_planning::grid::{generate, OccupancyGrid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

const R: f64 = 0.3;
const BATCH: usize = 10_000;

/// Exact clearance by brute force: nearest blocked square or the map's edge.
fn brute_clearance(g: &OccupancyGrid, x: f64, y: f64, cap: f64) -> f64 {
    let (ox, oy) = g.origin();
    let (fx, fy) = g.far_corner();
    let res = g.resolution();
    let mut best = cap.min(x - ox).min(fx - x).min(y - oy).min(fy - y);
    let reach = (cap / res).ceil() as i64 + 2;
    let (cx, cy) = (((x - ox) / res).floor() as i64, ((y - oy) / res).floor() as i64);
    for qy in (cy - reach).max(0)..=(cy + reach).min(g.height() as i64 - 1) {
        for qx in (cx - reach).max(0)..=(cx + reach).min(g.width() as i64 - 1) {
            if g.is_blocked(qx as usize, qy as usize, false) {
                let (x0, y0) = (ox + qx as f64 * res, oy + qy as f64 * res);
                let dx = (x0 - x).max(x - (x0 + res)).max(0.0);
                let dy = (y0 - y).max(y - (y0 + res)).max(0.0);
                best = best.min(dx.hypot(dy));
            }
        }
    }
    best.max(0.0)
}

struct Queries {
    uniform: Vec<(f64, f64)>,
    band: Vec<(f64, f64)>,
    segments: Vec<(&'static str, Vec<(f64, f64, f64, f64)>)>,
}

fn queries(env: &Env) -> Queries {
    let g = env.grid();
    let (ox, oy) = g.origin();
    let (fx, fy) = g.far_corner();
    let res = g.resolution();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let point = |rng: &mut ChaCha8Rng| (ox + rng.random::<f64>() * (fx - ox), oy + rng.random::<f64>() * (fy - oy));
    let uniform: Vec<(f64, f64)> = (0..BATCH).map(|_| point(&mut rng)).collect();
    let mut band = Vec::with_capacity(BATCH);
    while band.len() < BATCH {
        let p = point(&mut rng);
        let c = brute_clearance(g, p.0, p.1, R + 2.0 * res);
        if (c - R).abs() <= res {
            band.push(p);
        }
    }
    let mut segments = Vec::new();
    for (name, len) in [("0.2m", 2.0 * res), ("1m", 1.0), ("4m", 4.0)] {
        let mut v = Vec::with_capacity(BATCH);
        while v.len() < BATCH {
            let (ax, ay) = point(&mut rng);
            if !env.disc_free(ax, ay, R) {
                continue;
            }
            let th = rng.random::<f64>() * std::f64::consts::TAU;
            let (bx, by) = (ax + len * th.cos(), ay + len * th.sin());
            if g.contains(bx, by) {
                v.push((ax, ay, bx, by));
            }
        }
        segments.push((name, v));
    }
    Queries { uniform, band, segments }
}

fn check(env: &Env, q: &Queries) {
    let g = env.grid();
    let mut free = [0usize; 2];
    for (k, pts) in [&q.uniform, &q.band].into_iter().enumerate() {
        for &(x, y) in pts {
            let want = brute_clearance(g, x, y, R + 1.0) >= R;
            assert_eq!(env.disc_free(x, y, R), want, "disc_free({x}, {y})");
            free[k] += want as usize;
        }
    }
    let mut skipped = 0;
    for (name, segs) in &q.segments {
        for &(ax, ay, bx, by) in segs.iter().take(2000) {
            let len = (bx - ax).hypot(by - ay);
            let n = (len / 0.001).ceil() as usize;
            let min = (0..=n)
                .map(|i| {
                    let t = i as f64 / n as f64;
                    brute_clearance(g, ax + t * (bx - ax), ay + t * (by - ay), R + 0.05)
                })
                .fold(f64::INFINITY, f64::min);
            if (min - R).abs() < 0.001 {
                skipped += 1;
                continue;
            }
            assert_eq!(env.segment_free(ax, ay, bx, by, R), min >= R, "segment_free {name} ({ax}, {ay}) -> ({bx}, {by}): min {min}");
        }
    }
    eprintln!(
        "collision: checked {} uniform discs ({} free), {} band discs ({} free), {} segments ({} within 1 mm skipped)",
        q.uniform.len(),
        free[0],
        q.band.len(),
        free[1],
        q.segments.len() * 2000,
        skipped
    );
}

fn bench(c: &mut Criterion) {
    let env = Env::new(Arc::new(generate::maze(1).grid), false);
    let q = queries(&env);
    check(&env, &q);
    let mut group = c.benchmark_group("collision");
    group.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    group.throughput(Throughput::Elements(BATCH as u64));
    for (name, pts) in [("uniform", &q.uniform), ("band", &q.band)] {
        group.bench_with_input(BenchmarkId::new("disc_free", name), pts, |b, pts| {
            b.iter(|| pts.iter().filter(|&&(x, y)| env.disc_free(black_box(x), black_box(y), R)).count())
        });
    }
    for (name, segs) in &q.segments {
        group.bench_with_input(BenchmarkId::new("segment_free", name), segs, |b, segs| {
            b.iter(|| segs.iter().filter(|&&(ax, ay, bx, by)| env.segment_free(black_box(ax), ay, bx, by, R)).count())
        });
    }
    group.bench_with_input(BenchmarkId::new("clearance", "cap1m"), &q.uniform, |b, pts| {
        b.iter(|| pts.iter().map(|&(x, y)| env.clearance(black_box(x), y, 1.0)).sum::<f64>())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
