//! Compiles `motionmap.proto` with protox (no system protoc) into OUT_DIR.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=motionmap.proto");
    let fds = protox::compile(["motionmap.proto"], ["."])?;
    tonic_prost_build::configure().compile_fds(fds)?;
    Ok(())
}
