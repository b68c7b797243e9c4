//! The three map formats and the scenario format, read from real files: the shipped demo
//! maps (`maps/demo.{map,yaml,pgm,json}` draw the same room), the Moving AI benchmark files,
//! and small files written here for every variant and error path.
use nomopp_planning::grid::load::{
    load_map, map_id_for,
    movingai::load_movingai,
    ros_map::load_ros_map,
    scen::load_scen,
};
use nomopp_planning::grid::{GridError, OccupancyGrid};
use std::path::{Path, PathBuf};

mod common;
use common::{benchmark_dir, repo, scenario_files};

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("loaders-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, bytes).unwrap();
    p
}

const YAML: &str = "image: m.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

/// A 3 x 2 image: top row occupied, unknown, free; bottom row free, free, occupied.
const PIXELS: [u8; 6] = [0, 205, 254, 254, 254, 0];

#[test]
fn the_demo_maps_agree_with_each_other() {
    let ros = load_map(repo().join("maps/demo.yaml")).unwrap();
    let json = load_map(repo().join("maps/demo.json")).unwrap();
    let mai = load_map(repo().join("maps/demo.map")).unwrap();
    assert_eq!(ros, json);
    assert_eq!((ros.width(), ros.height(), ros.resolution(), ros.origin()), (24, 16, 0.25, (-1.0, -2.0)));
    assert_eq!((mai.width(), mai.height(), mai.resolution(), mai.origin()), (24, 16, 1.0, (0.0, 0.0)));
    // The .map's first row is cy = 0; the image's first row is cy = height - 1.
    for row in 0..16 {
        for col in 0..24 {
            assert_eq!(mai.is_blocked(col, row, false), ros.is_blocked(col, 15 - row, false), "({col}, {row})");
        }
    }
    assert!(ros.data().contains(&-1), "the demo has an unknown corner");
    assert_eq!(map_id_for("maps/demo.yaml"), "demo");
}

#[test]
fn every_benchmark_map_loads_including_the_one_without_a_final_newline() {
    let dir = benchmark_dir();
    for (name, w, h, free) in [
        ("maze-32-32-2.map", 32, 32, 666),
        ("warehouse-10-20-10-2-1.map", 161, 63, 5699),
        ("warehouse-20-40-10-2-2.map", 340, 164, 38756),
        ("room-64-64-8.map", 64, 64, 3232),
        ("random-32-32-20.map", 32, 32, 819),
        ("den312d.map", 65, 81, 2445),
        ("Berlin_1_256.map", 256, 256, 47540),
    ] {
        let g = load_movingai(&dir.join(name)).unwrap();
        assert_eq!((g.width(), g.height()), (w, h), "{name}");
        assert_eq!(w * h - g.blocked_count(false), free, "{name}");
    }
    let bytes = std::fs::read(dir.join("Berlin_1_256.map")).unwrap();
    assert_ne!(bytes.last(), Some(&b'\n'));
    // random-32-32-20 has one T at x=30, y=17: impassable, at cx = 30, cy = 17.
    let g = load_movingai(&dir.join("random-32-32-20.map")).unwrap();
    assert!(g.is_blocked(30, 17, true));
}

#[test]
fn crlf_maps_read_like_lf_maps() {
    let dir = scratch("crlf");
    let lf = std::fs::read_to_string(benchmark_dir().join("maze-32-32-2.map")).unwrap();
    let crlf = lf.replace('\n', "\r\n");
    let a = load_movingai(&write(&dir, "lf.map", lf.as_bytes())).unwrap();
    let b = load_movingai(&write(&dir, "crlf.map", crlf.as_bytes())).unwrap();
    let c = load_movingai(&write(&dir, "nofinal.map", crlf.trim_end().as_bytes())).unwrap();
    assert_eq!(a, b);
    assert_eq!(a, c);
}

#[test]
fn malformed_movingai_files_name_file_and_line() {
    let dir = scratch("mai-bad");
    for (text, line) in [
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", 6),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n....\n", 6),
        ("type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n...\r\n", 6),
        ("type octile\nheight 1\nwidth 3\nmap\n...\n@@@\n", 6),
        ("type octile\nheight -2\nwidth 3\nmap\n", 2),
        ("type octile\nheight 2\nmap\n", 3),
        ("type octile\nheight 2\nwidth 3\n", 4),
        ("type octile\nfoo 2\n", 2),
    ] {
        let p = write(&dir, "bad.map", text.as_bytes());
        match load_map(&p) {
            Err(e @ GridError::Line { .. }) => {
                let GridError::Line { line: l, .. } = &e else { unreachable!() };
                assert_eq!(*l, line, "{text:?}: {e}");
                assert!(e.to_string().starts_with(&format!("{}:{line}:", p.display())), "{e}");
            }
            other => panic!("{text:?}: {other:?}"),
        }
    }
}

#[test]
fn ros_maps_in_every_pgm_variant_read_alike() {
    let dir = scratch("ros");
    let p5 = [b"P5\n3 2\n255\n".as_slice(), &PIXELS].concat();
    let p5_16: Vec<u8> = [b"P5\n3 2\n65535\n".as_slice()]
        .into_iter()
        .flatten()
        .copied()
        .chain(PIXELS.iter().flat_map(|v| {
            let w = (*v as u32 * 65535 / 255) as u16;
            w.to_be_bytes()
        }))
        .collect();
    let p2 = format!("P2\n# plain\n3 2\n255\n{}\n", PIXELS.map(|v| v.to_string()).join(" "));
    let mut grids = Vec::new();
    for (name, img) in [("p5.pgm", p5), ("p5_16.pgm", p5_16), ("p2.pgm", p2.into_bytes())] {
        write(&dir, name, &img);
        let y = write(&dir, &format!("{name}.yaml"), YAML.replace("m.pgm", name).as_bytes());
        grids.push(load_ros_map(&y).unwrap());
    }
    let want = OccupancyGrid::new(3, 2, 0.5, (1.0, -2.0), vec![0, 0, 100, 100, -1, 0]).unwrap();
    for g in &grids {
        assert_eq!(g, &want);
    }
    // The image path is relative to the yaml, wherever the command runs from.
    write(&dir, "sub/img/m.pgm", &[b"P5\n3 2\n255\n".as_slice(), &PIXELS].concat());
    let y = write(&dir, "sub/m.yaml", YAML.replace("m.pgm", "img/m.pgm").as_bytes());
    assert_eq!(load_map(&y).unwrap(), want);
}

#[test]
fn ros_negate_scale_and_raw_modes() {
    let dir = scratch("modes");
    write(&dir, "m.pgm", &[b"P5\n3 1\n255\n".as_slice(), &[0, 128, 255]].concat());
    let load = |extra: &str| load_map(write(&dir, "m.yaml", format!("{}{extra}", YAML.replace("negate: 0\n", "")).as_bytes())).unwrap();
    assert_eq!(load("negate: 0\n").data(), &[100, -1, 0]);
    assert_eq!(load("negate: 1\n").data(), &[0, -1, 100]);
    let scale = load("negate: 0\nmode: scale\n");
    assert_eq!((scale.data()[0], scale.data()[2]), (100, 0));
    assert!((1..=99).contains(&scale.data()[1]), "{:?}", scale.data());
    // Raw: the pixel value itself; above 100 (not a cell value) reads as unknown.
    write(&dir, "m.pgm", &[b"P5\n3 1\n255\n".as_slice(), &[0, 42, 255]].concat());
    assert_eq!(load("negate: 0\nmode: raw\n").data(), &[0, 42, -1]);
}

#[test]
fn ros_errors_name_the_file_and_field_or_line() {
    let dir = scratch("ros-bad");
    write(&dir, "m.pgm", &[b"P5\n3 2\n255\n".as_slice(), &PIXELS].concat());
    for (yaml, field) in [
        (YAML.replace("resolution: 0.5", "resolution: .nan"), "resolution"),
        (YAML.replace("resolution: 0.5", "resolution: NaN"), "resolution"),
        (YAML.replace("resolution: 0.5", "resolution: inf"), "resolution"),
        (YAML.replace("[1.0, -2.0, 0.0]", "[1.0, -2.0]"), "origin"),
        (YAML.replace("[1.0, -2.0, 0.0]", "[1.0, -infinity, 0.0]"), "origin"),
        (YAML.replace("occupied_thresh: 0.65\n", ""), "occupied_thresh"),
        (YAML.replace("image: m.pgm\n", ""), "image"),
        (format!("{YAML}mode: fuzzy\n"), "mode"),
    ] {
        let p = write(&dir, "m.yaml", yaml.as_bytes());
        match load_map(&p) {
            Err(e @ GridError::Field { .. }) => {
                assert!(e.to_string().starts_with(&format!("{}: field `{field}`", p.display())), "{e}")
            }
            other => panic!("{yaml}: {other:?}"),
        }
    }
    let p = write(&dir, "m.yaml", format!("{YAML}  indented: 1\n").as_bytes());
    assert!(matches!(load_map(&p), Err(GridError::Line { line: 7, .. })));
    // A missing image is an Io error naming the image.
    let p = write(&dir, "m.yaml", YAML.replace("m.pgm", "missing.pgm").as_bytes());
    match load_map(&p) {
        Err(e @ GridError::Io { .. }) => assert!(e.to_string().contains("missing.pgm"), "{e}"),
        other => panic!("{other:?}"),
    }
    // A broken image is a Field error naming the image.
    write(&dir, "short.pgm", b"P5\n3 2\n255\n\0\0");
    let p = write(&dir, "m.yaml", YAML.replace("m.pgm", "short.pgm").as_bytes());
    match load_map(&p) {
        Err(e @ GridError::Field { .. }) => assert!(e.to_string().contains("short.pgm: field `pixels`"), "{e}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn json_maps_and_their_errors() {
    let dir = scratch("json");
    let p = write(&dir, "m.json", br#"{"width":2,"height":1,"resolution":0.1,"origin":{"x":0,"y":0},"data":[0,100],"extra":1}"#);
    assert_eq!(load_map(&p).unwrap().data(), &[0, 100]);
    for bad in [
        &br#"{"width":2,"height":1,"resolution":0.1,"origin":{"x":0,"y":0},"data":[0]}"#[..],
        br#"{"width":2,"height":1,"resolution":0,"origin":{"x":0,"y":0},"data":[0,0]}"#,
        br#"{"width":2,"height":1,"resolution":0.1,"origin":{"x":0},"data":[0,0]}"#,
        br#"{"width":2,"height":1,"resolution":0.1,"origin":{"x":0,"y":0},"data":[0,-2]}"#,
        b"not json",
    ] {
        let p = write(&dir, "bad.json", bad);
        match load_map(&p) {
            Err(e @ GridError::Field { .. }) => assert!(e.to_string().starts_with(&format!("{}: field `Map`", p.display()))),
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn unknown_extensions_and_missing_files() {
    let e = load_map("maps/demo.png").unwrap_err();
    assert!(matches!(&e, GridError::Field { field, .. } if field == "extension"), "{e}");
    for p in ["/nonexistent/a.map", "/nonexistent/a.yaml", "/nonexistent/a.json"] {
        match load_map(p) {
            Err(e @ GridError::Io { .. }) => assert!(e.to_string().starts_with(p)),
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn scenario_files_load_with_their_quirks() {
    let dir = benchmark_dir();
    let den = load_scen(&dir.join("den312d.map.scen")).unwrap();
    assert_eq!(den.len(), 320);
    assert_eq!(den[0].map, "maps/dao/den312d.map");
    assert_eq!((den[0].start, den[0].goal), ((10, 11), (13, 12)));
    let total: usize = scenario_files().iter().map(|p| load_scen(p).unwrap().len()).sum();
    assert_eq!(total, 4560);
    let tmp = scratch("scen");
    let p = write(&tmp, "bad.scen", b"version 1\n0\tm.map\t1\t1\t0\t0\t0\n");
    let e = load_scen(&p).unwrap_err();
    assert!(e.to_string().starts_with(&format!("{}:2:", p.display())), "{e}");
}

#[test]
fn files_over_the_limits_are_refused_without_reading_them_whole() {
    use nomopp_planning::grid::load::{MAX_MAP_FILE_BYTES, MAX_YAML_BYTES};
    let dir = scratch("limits");
    // A yaml whose image never ends, and a yaml that never ends itself.
    let zero = write(&dir, "zero.yaml", YAML.replace("image: m.pgm", "image: /dev/zero").as_bytes());
    std::os::unix::fs::symlink("/dev/zero", dir.join("endless.yaml")).unwrap();
    // Sparse files one byte over the limit: refused from their size.
    let big = |name: &str, len: u64| {
        let p = dir.join(name);
        std::fs::File::create(&p).unwrap().set_len(len).unwrap();
        p
    };
    let cases = [
        zero,
        dir.join("endless.yaml"),
        big("big.map", MAX_MAP_FILE_BYTES + 1),
        big("big.json", MAX_MAP_FILE_BYTES + 1),
        big("big.yaml", MAX_YAML_BYTES + 1),
    ];
    for p in &cases {
        let t0 = std::time::Instant::now();
        match load_map(p) {
            Err(GridError::Invalid(m)) => assert!(m.contains("limit of") && m.contains(p.file_name().unwrap().to_str().unwrap()) || m.contains("/dev/zero"), "{m}"),
            other => panic!("{p:?}: {other:?}"),
        }
        assert!(t0.elapsed() < std::time::Duration::from_secs(10), "{p:?}");
    }
    // An image of exactly the limit is read (and then refused for what it holds).
    let img = big("edge.pgm", MAX_MAP_FILE_BYTES);
    let y = write(&dir, "edge.yaml", YAML.replace("image: m.pgm", &format!("image: {}", img.display())).as_bytes());
    assert!(matches!(load_map(&y), Err(GridError::Field { .. })));
}
