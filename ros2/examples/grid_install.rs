//! How long a large `/map` takes from CDR to a map the service plans on: a 4000 x 4000
//! `nav_msgs/OccupancyGrid` (16 M cells, the service's default cell limit; 0.05 m cells,
//! 200 x 200 m, shelves of occupied cells and an unknown border) through each stage the
//! front and the service run on it:
//!
//! 1. CDR decode (`cdr::decode`, with the front's payload limit);
//! 2. the conversion to the protocol's Map (`convert::map_from_occupancy_grid`);
//! 3. the front's JSON encoding of it for `{p}/maps/{id}` (`serde_json::to_vec`);
//! 4. the service's decode and checks of that JSON (`validate::decode_map`);
//! 5. its grid (`OccupancyGrid::from_map`) and map version, with the distance field
//!    (`MapVersion::build`), after which plans are made on it.
//!
//! The zenoh put between stages 3 and 4 is not in it (on loopback it moves the JSON at
//! memory speed). Each stage is timed `--reps` times (default 3); the median is printed.
//!
//!     cargo run --release -p nomopp-ros2 --example grid_install [-- --reps N]
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::supervise::MapVersion;
use nomopp_proto::validate::{self, Limits};
use nomopp_ros2::{cdr, convert};
use std::time::Instant;

const SIDE: u32 = 4000;
const RESOLUTION: f32 = 0.05;

/// Shelves 1 m deep every 4 m, 20 m long with 4 m gaps, inside a 1 m border of unknown cells.
fn warehouse_grid() -> cdr::OccupancyGrid {
    let n = SIDE as usize;
    let cells_per_m = (1.0 / RESOLUTION) as usize;
    let mut data = vec![0i8; n * n];
    for cy in 0..n {
        for cx in 0..n {
            let border = cx < cells_per_m || cy < cells_per_m || cx >= n - cells_per_m || cy >= n - cells_per_m;
            let (x_m, y_m) = (cx / cells_per_m, cy / cells_per_m);
            let shelf = y_m % 4 == 2 && x_m % 24 >= 2 && x_m % 24 < 22;
            data[cy * n + cx] = if border { -1 } else if shelf { 100 } else { 0 };
        }
    }
    cdr::OccupancyGrid {
        header: cdr::Header { stamp: cdr::Time::default(), frame_id: "map".into() },
        info: cdr::MapMetaData { resolution: RESOLUTION, width: SIDE, height: SIDE, ..Default::default() },
        data,
    }
}

fn median_ms(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    1e3 * xs[xs.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let reps = match args.iter().position(|a| a == "--reps") {
        Some(i) => args.get(i + 1).ok_or("--reps takes a number")?.parse::<usize>()?.max(1),
        None => 3,
    };
    let limits = Limits::default();
    let bytes = cdr::encode(&warehouse_grid())?;
    println!("4000 x 4000 OccupancyGrid: {} bytes of CDR; {reps} repetitions, medians", bytes.len());
    let mut times: [Vec<f64>; 5] = Default::default();
    let mut json_len = 0;
    for _ in 0..reps {
        let t = Instant::now();
        let grid: cdr::OccupancyGrid = cdr::decode(&bytes, limits.max_payload_bytes)?;
        times[0].push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let map = convert::map_from_occupancy_grid(&grid, convert::UnknownCells::Occupied)?;
        times[1].push(t.elapsed().as_secs_f64());
        drop(grid);
        let t = Instant::now();
        let json = serde_json::to_vec(&map)?;
        times[2].push(t.elapsed().as_secs_f64());
        json_len = json.len();
        drop(map);
        let t = Instant::now();
        let map = validate::decode_map(&json, &limits).map_err(|e| e.message)?;
        times[3].push(t.elapsed().as_secs_f64());
        drop(json);
        let t = Instant::now();
        let grid = OccupancyGrid::from_map(&map)?;
        let version = MapVersion::build("ros".into(), 1, grid);
        times[4].push(t.elapsed().as_secs_f64());
        std::hint::black_box(&version);
    }
    let names = [
        "CDR decode",
        "to the protocol's Map",
        "JSON encode (front)",
        "JSON decode + checks (service)",
        "grid + map version with distance field (service)",
    ];
    let mut total = 0.0;
    for (name, t) in names.iter().zip(times) {
        let ms = median_ms(t);
        total += ms;
        println!("{name:<50} {ms:>9.1} ms");
    }
    println!("{:<50} {total:>9.1} ms (JSON for the service: {json_len} bytes)", "total");
    if json_len > limits.max_payload_bytes {
        println!("note: the JSON is over the service's default payload limit ({} bytes)", limits.max_payload_bytes);
    }
    Ok(())
}
