//! The Dockerfile's runtime stage, built without a registry (a debootstrap base, buildah)
//! and run: it serves as its non-root user with its database in the data directory
//! (`tests/image/check-runtime-stage.sh` says how). Opt-in, since it needs root, buildah,
//! debootstrap and Debian's archive, and takes minutes: `QUAKEDRIVE_IMAGE_TEST=1`.

use std::process::Command;

#[test]
fn the_images_runtime_stage_serves_as_its_service_user() {
    if std::env::var_os("QUAKEDRIVE_IMAGE_TEST").is_none() {
        eprintln!("skipped: set QUAKEDRIVE_IMAGE_TEST=1 to build and run the image's runtime stage (needs root, buildah, debootstrap)");
        return;
    }
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/image/check-runtime-stage.sh"
    );
    let out = Command::new("bash")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_quakedrive"))
        .output()
        .expect("bash runs");
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
