//! The `motionmap.v1` gRPC contract: messages, client and server stubs generated from
//! `motionmap.proto` at build time.

#![allow(clippy::all)]

tonic::include_proto!("motionmap.v1");
