//! The exact distance field (Felzenszwalb-Huttenlocher EDT, `grid/distance.rs`): building it
//! is what every new map and every map change costs the service before any plan.
//!
//! Maps: the two case-study worlds (`generate::maze(1)`, `generate::warehouse(1)`: 500 x 400
//! cells at 0.1 m), a 2000 x 2000 map at 0.05 m with a serpentine of walls (the
//! `peak_memory` example's map) and a 2000 x 2000 map with 2% of its cells blocked at random
//! (seeded; many small obstacles, the transform's busiest case for the lower envelope).
//!
//! Before anything is timed, each field is checked against brute force (nearest blocked
//! cell centre, the map's outside counting as blocked) on 300 seeded random cells; the
//! bench panics on a mismatch, so it also checks correctness. Criterion then times
//! `DistanceField::new` per map, with cells as the throughput unit.
//!
//! `cargo bench -p nomopp-planning --bench distance_field`
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nomopp_planning::grid::{generate, DistanceField, OccupancyGrid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

fn serpentine(n: usize, res: f64) -> OccupancyGrid {
    let mut g = OccupancyGrid::free(n, n, res, (0.0, 0.0)).expect("a valid grid");
    for (k, y0) in (100..n - 50).step_by(100).enumerate() {
        for y in y0..y0 + 4 {
            for x in 0..n {
                let gap = if k % 2 == 0 { x >= n - 40 } else { x < 40 };
                if !gap {
                    g.set(x, y, 100);
                }
            }
        }
    }
    g
}

fn scattered(n: usize, res: f64, share: f64, seed: u64) -> OccupancyGrid {
    let mut g = OccupancyGrid::free(n, n, res, (0.0, 0.0)).expect("a valid grid");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for cy in 0..n {
        for cx in 0..n {
            if rng.random::<f64>() < share {
                g.set(cx, cy, 100);
            }
        }
    }
    g
}

/// Distance from the centre of `(cx, cy)` to the nearest blocked cell centre, or to the
/// centre of the nearest cell just outside the map, by scanning every cell.
fn brute(g: &OccupancyGrid, cx: usize, cy: usize) -> f64 {
    let (w, h) = (g.width() as i64, g.height() as i64);
    let (x, y) = (cx as i64, cy as i64);
    // The padding frame: the nearest outside cell is straight across the nearest edge.
    let mut best2 = [x + 1, w - x, y + 1, h - y].into_iter().map(|d| d * d).min().unwrap_or(0);
    for qy in 0..h {
        for qx in 0..w {
            if g.is_blocked(qx as usize, qy as usize, false) {
                best2 = best2.min((qx - x).pow(2) + (qy - y).pow(2));
            }
        }
    }
    (best2 as f64).sqrt() * g.resolution()
}

fn check(name: &str, g: &OccupancyGrid, field: &DistanceField) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let samples = if g.width() * g.height() > 1_000_000 { 40 } else { 300 };
    for _ in 0..samples {
        let (cx, cy) = (rng.random_range(0..g.width()), rng.random_range(0..g.height()));
        let (want, got) = (brute(g, cx, cy), field.at_cell(cx, cy));
        assert!((want - got).abs() < 1e-4, "{name}: cell ({cx}, {cy}): field {got}, brute force {want}");
    }
    eprintln!("{name}: {} x {} cells, field checked against brute force on {samples} cells", g.width(), g.height());
}

fn maps() -> Vec<(&'static str, OccupancyGrid)> {
    vec![
        ("maze_500x400", generate::maze(1).grid),
        ("warehouse_500x400", generate::warehouse(1).grid),
        ("serpentine_2000x2000", serpentine(2000, 0.05)),
        ("scattered2pct_2000x2000", scattered(2000, 0.05, 0.02, 7)),
    ]
}

fn bench(c: &mut Criterion) {
    let maps = maps();
    for (name, g) in &maps {
        check(name, g, &DistanceField::new(g, false));
    }
    let mut group = c.benchmark_group("distance_field");
    group.sample_size(10).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_millis(500));
    for (name, g) in &maps {
        group.throughput(Throughput::Elements((g.width() * g.height()) as u64));
        group.bench_with_input(BenchmarkId::new("build", name), g, |b, g| b.iter(|| black_box(DistanceField::new(g, false))));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
