//! control_msgs' FollowJointTrajectory action (`interfaces/control_msgs`, the Jazzy release's
//! field lists) through hiroz's own code generator: its Rust types, CDR and type hashes.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let interfaces = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("interfaces");
    println!("cargo:rerun-if-changed={}", interfaces.display());
    // SAFETY: a build script is one thread
    unsafe { std::env::set_var("HIROZ_MSG_PATH", interfaces.join("control_msgs")) };
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    hiroz_codegen::generate_user_messages(&out, false)?;
    Ok(())
}
