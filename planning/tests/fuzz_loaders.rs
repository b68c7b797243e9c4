//! Fuzz-style properties of the map loaders: random bytes and mutated valid files (bytes
//! flipped, cut, spliced, header numbers replaced by extreme ones) for the Moving AI
//! `.map` and `.scen` readers, the ROS map_server `.yaml` reader and its PGM decoder, and
//! the contract's JSON Map never panic: each returns a grid or a typed [`GridError`]. A few
//! cases go through real files and `load_map`.
use nomopp_planning::grid::load::{json::parse_json_map, load_map, movingai::parse_movingai, ros_map, scen::parse_scen};
use nomopp_planning::grid::GridError;
use nomopp_proto::testkit::{self, Mutation, Numbers};
use proptest::prelude::*;
use std::path::Path;

const MOVINGAI: &str = "type octile\nheight 3\nwidth 4\nmap\n.@..\n..T.\nGS..\n";
const YAML: &str = "image: m.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n";
const PGM_P2: &str = "P2\n3 2\n255\n0 205 254\n254 254 0\n";
const JSON: &str = r#"{"width":3,"height":2,"resolution":0.5,"origin":{"x":-1,"y":2},"data":[0,0,100,-1,0,0]}"#;
const SCEN: &str = "version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t3.41421356\n";

fn pgm_p5() -> Vec<u8> {
    [b"P5\n# c\n3 2\n255\n".as_slice(), &[0, 205, 254, 254, 254, 0]].concat()
}

/// Every parser on `bytes`: each must return (a grid whose size matches its data, or an error).
fn parse_all(bytes: &[u8]) {
    let ok = |r: Result<nomopp_planning::grid::OccupancyGrid, GridError>| {
        if let Ok(g) = r {
            assert_eq!(g.data().len(), g.width() * g.height());
        }
    };
    ok(parse_movingai(bytes, "f.map"));
    ok(parse_json_map(bytes, "f.json"));
    let _ = parse_scen(bytes, "f.scen");
    let yaml = ros_map::parse_map_yaml(bytes, Path::new("/maps/f.yaml"));
    let img = ros_map::parse_pgm(bytes, "f.pgm");
    if let Ok(img) = &img {
        assert_eq!(img.pixels.len(), img.width * img.height);
        let y = ros_map::parse_map_yaml(YAML.as_bytes(), Path::new("/maps/f.yaml")).unwrap();
        ok(ros_map::grid_from_image(&y, img));
    }
    if let Ok(y) = &yaml {
        let img = ros_map::parse_pgm(&pgm_p5(), "f.pgm").unwrap();
        ok(ros_map::grid_from_image(y, &img));
    }
}

/// A mutation of a valid file, header numbers replaced by extreme ones.
fn mutation() -> impl Strategy<Value = Mutation> {
    let extreme = prop_oneof![
        Just("0".to_string()),
        Just("1e300".to_string()),
        Just("1e-300".to_string()),
        Just("1e308".to_string()),
        Just("4294967296".to_string()),
        Just("18446744073709551616".to_string()),
        Just("99999999999".to_string()),
        Just("65536".to_string()),
        Just("nan".to_string()),
        Just("-inf".to_string()),
        any::<u64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
    ];
    testkit::mutation(extreme)
}

fn apply(b: Vec<u8>, m: &Mutation) -> Vec<u8> {
    testkit::apply(b, m, Numbers::Digits)
}

fn bases() -> Vec<Vec<u8>> {
    vec![MOVINGAI.into(), YAML.into(), PGM_P2.into(), pgm_p5(), JSON.into(), SCEN.into()]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        parse_all(&bytes);
    }

    #[test]
    fn mutated_files_never_panic(which in 0usize..6, ms in prop::collection::vec(mutation(), 1..4)) {
        let mut b = bases()[which].clone();
        for m in &ms {
            if b.is_empty() {
                break;
            }
            b = apply(b, m);
        }
        parse_all(&b);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    /// Through real files: a yaml and its image, both mutated, loaded by `load_map`.
    #[test]
    fn mutated_ros_maps_load_or_fail_cleanly(my in prop::collection::vec(mutation(), 0..3), mi in prop::collection::vec(mutation(), 0..3), p5 in any::<bool>()) {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-ros-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut y = YAML.as_bytes().to_vec();
        for m in &my {
            if !y.is_empty() { y = apply(y, m); }
        }
        let mut img = if p5 { pgm_p5() } else { PGM_P2.as_bytes().to_vec() };
        for m in &mi {
            if !img.is_empty() { img = apply(img, m); }
        }
        std::fs::write(dir.join("m.pgm"), &img).unwrap();
        std::fs::write(dir.join("m.yaml"), &y).unwrap();
        if let Ok(g) = load_map(dir.join("m.yaml")) {
            assert_eq!(g.data().len(), g.width() * g.height());
        }
    }
}

#[test]
fn the_unmutated_files_parse() {
    assert!(parse_movingai(MOVINGAI.as_bytes(), "f.map").is_ok());
    assert!(parse_json_map(JSON.as_bytes(), "f.json").is_ok());
    assert!(parse_scen(SCEN.as_bytes(), "f.scen").is_ok());
    assert!(ros_map::parse_map_yaml(YAML.as_bytes(), Path::new("/maps/f.yaml")).is_ok());
    assert!(ros_map::parse_pgm(PGM_P2.as_bytes(), "f.pgm").is_ok());
    assert!(ros_map::parse_pgm(&pgm_p5(), "f.pgm").is_ok());
}
