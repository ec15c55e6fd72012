//! motionmap engine: BVH takes in, a searchable motion map out.
//!
//! The modules follow the pipeline of the paper (Sakamoto, Kuriyama & Kaneko, *Motion map*):
//! [`bvh`] reads and cuts takes, [`pose`] turns a take into posture vectors, [`samples`]
//! picks the training postures, [`som`] trains the map, [`bmu`] maps frames to nodes,
//! [`cluster`] finds the posture icons and [`index`] answers key-posture searches.
//! [`synth`] writes synthetic takes with known answers for tests and benches.
//! Nothing here knows about gRPC, redb or tokio.

pub mod archive;
pub mod auth;
pub mod bmu;
pub mod bvh;
pub mod cluster;
pub mod config;
pub mod http;
pub mod index;
pub mod pose;
pub mod render;
pub mod samples;
pub mod service;
pub mod som;
pub mod store;
pub mod synth;
pub mod watch;
