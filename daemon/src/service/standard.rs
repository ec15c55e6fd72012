//! The standard gRPC services beside `motionmap.v1.MotionMap`: `grpc.health.v1.Health`
//! (`SERVING` once a map exists, `NOT_SERVING` before, for the whole server `""` and for
//! `motionmap.v1.MotionMap`) and server reflection, v1 and v1alpha, so that `grpcurl list`
//! and `grpcurl describe` work without the proto file. They are added to the same tonic
//! server as the main service, so the token interceptor guards them too.

use crate::archive::{Archive, Event};
use motionmap_proto as pb;
use std::sync::Arc;
use tonic_health::ServingStatus;
use tonic_health::server::HealthReporter;

/// The service name health checks ask about (besides `""`, the whole server).
pub const SERVICE_NAME: &str = "motionmap.v1.MotionMap";

/// The health service, kept up to date from the archive's events on a task of its own.
pub fn health(
    archive: &Arc<Archive>,
) -> tonic_health::pb::health_server::HealthServer<impl tonic_health::pb::health_server::Health> {
    let (reporter, server) = tonic_health::server::health_reporter();
    // Subscribe before looking, so a generation swapped in between is not missed.
    let mut events = archive.subscribe();
    let has_map = archive.status().generation > 0;
    tokio::spawn(async move {
        set(&reporter, has_map).await;
        if has_map {
            // A map, once trained, is only ever replaced by a newer one.
            return;
        }
        loop {
            match events.recv().await {
                Ok(Event::Generation { .. }) => {
                    set(&reporter, true).await;
                    return;
                }
                Ok(_) | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                Err(tokio::sync::broadcast::error::RecvError::Closed) => return,
            }
        }
    });
    server
}

async fn set(reporter: &HealthReporter, serving: bool) {
    let status = if serving {
        ServingStatus::Serving
    } else {
        ServingStatus::NotServing
    };
    reporter.set_service_status("", status).await;
    reporter.set_service_status(SERVICE_NAME, status).await;
}

/// The file descriptor sets reflection serves: motionmap's and the health service's.
fn reflection_builder() -> tonic_reflection::server::Builder<'static> {
    tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(pb::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
}

/// Server reflection v1 (`grpc.reflection.v1.ServerReflection`).
pub fn reflection_v1() -> Result<
    tonic_reflection::server::v1::ServerReflectionServer<
        impl tonic_reflection::server::v1::ServerReflection,
    >,
    tonic_reflection::server::Error,
> {
    reflection_builder().build_v1()
}

/// Server reflection v1alpha (`grpc.reflection.v1alpha.ServerReflection`), which older
/// clients (and grpcurl before 1.8.8) ask for.
pub fn reflection_v1alpha() -> Result<
    tonic_reflection::server::v1alpha::ServerReflectionServer<
        impl tonic_reflection::server::v1alpha::ServerReflection,
    >,
    tonic_reflection::server::Error,
> {
    reflection_builder().build_v1alpha()
}
