//! Generates `nav2_msgs/action/ComputePathToPose` with hiroz-codegen from the vendored Jazzy
//! `.action` (ros2/tests/bridge/nav2_msgs), the way hiroz's `generate_user_messages` does
//! (standard packages referenced from `hiroz_msgs`, hashed from hiroz-codegen's bundled
//! Jazzy interfaces), but from a fixed path instead of `HIROZ_MSG_PATH`.
use std::collections::HashSet;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?);
    let nav2 = manifest.join("../../tests/bridge/nav2_msgs");
    let action = nav2.join("action/ComputePathToPose.action");
    // hiroz-codegen generates nothing, without an error, from a directory that is not there.
    anyhow::ensure!(action.is_file(), "no vendored nav2_msgs action at {}", action.display());
    println!("cargo:rerun-if-changed={}", action.display());
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let deps: Vec<PathBuf> = hiroz_codegen::discover_bundled_packages(false)?
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n != "nav2_msgs"))
        .collect();
    let config = hiroz_codegen::GeneratorConfig {
        generate_cdr: true,
        generate_protobuf: false,
        generate_type_info: true,
        is_humble: false,
        output_dir: out,
        external_crate: Some("hiroz_msgs".to_string()),
        local_packages: HashSet::from(["nav2_msgs".to_string()]),
        json_out: None,
    };
    let dep_refs: Vec<&std::path::Path> = deps.iter().map(|p| p.as_path()).collect();
    hiroz_codegen::MessageGenerator::new(config).generate_from_msg_files_with_deps(&[nav2.as_path()], &dep_refs)?;
    Ok(())
}
