//! The `motionmap.v1` gRPC contract: messages, client and server stubs generated from
//! `motionmap.proto` at build time, and [`json`], the one JSON rendering of its replies.

#[allow(clippy::all)]
mod generated {
    tonic::include_proto!("motionmap.v1");
}

pub use generated::*;

/// The encoded `FileDescriptorSet` of `motionmap.proto` (for gRPC server reflection).
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/motionmap_descriptor.bin"));

pub mod json;
