//! Compiles `motionmap.proto` with protox (no system protoc) into OUT_DIR, and writes its
//! encoded file descriptor set there for gRPC server reflection.

use prost::Message;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=motionmap.proto");
    let fds = protox::compile(["motionmap.proto"], ["."])?;
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("motionmap_descriptor.bin"), fds.encode_to_vec())?;
    tonic_prost_build::configure().compile_fds(fds)?;
    Ok(())
}
