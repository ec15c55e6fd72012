//! motionmapd, the archive server, on the motionmap engine: the redb [`store`], the live
//! [`archive`] (indexing, removal, retraining), the folder [`watch`]er, the gRPC
//! [`service`], the web UI's [`http`] adapter, [`auth`] for a team server and the daemon's
//! [`config`]. Callers' arguments become validated [`request`]s where they enter, and every
//! failure a caller can see is one [`error::Error`].

pub mod archive;
pub mod auth;
pub mod background;
pub mod config;
pub mod error;
pub mod glob;
pub mod http;
pub mod idle;
pub mod metrics;
pub mod request;
pub mod service;
pub mod store;
pub mod watch;
