//! The uavsim.v1 protocol: prost messages and tonic client/server, generated
//! at build time from `proto/uavsim/v1/uavsim.proto` (the one source of truth),
//! and gRPC's health service from `proto/grpc/health/v1/health.proto`.
#![allow(missing_docs, clippy::all)]

/// Package `uavsim.v1`.
pub mod v1 {
    tonic::include_proto!("uavsim.v1");

    /// Encoded `FileDescriptorSet` of the protocol, for gRPC reflection.
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("uavsim_descriptor");
}

/// Package `grpc.health.v1`: gRPC's health service, List included.
pub mod health {
    tonic::include_proto!("grpc.health.v1");

    /// Encoded `FileDescriptorSet` of the health service, for gRPC reflection.
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("health_descriptor");
}

pub mod codec;

/// Marks the messages clients send as requests for [`codec::UavsimCodec`].
macro_rules! wire {
    ($is_request:literal: $($t:ident),* $(,)?) => {
        $(impl codec::Wire for v1::$t { const IS_REQUEST: bool = $is_request; })*
    };
}
wire!(true: GetServerInfoRequest, CreateSessionRequest, GetSessionRequest, ListSessionsRequest,
    CloseSessionRequest, JoinSessionRequest, LeaveSessionRequest, ResetRequest, StepRequest,
    StreamRequest, GetWorldStatesRequest, ShareStepResultsRequest);
wire!(false: ServerInfo, CreateSessionResponse, SessionInfo, ListSessionsResponse,
    CloseSessionResponse, JoinSessionResponse, LeaveSessionResponse, ResetResponse, StepResponse,
    StreamResponse, WorldStates, ShareStepResultsResponse);

/// The protocol version string servers report.
pub const PROTOCOL_VERSION: &str = "uavsim.v1";
