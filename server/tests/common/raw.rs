//! Raw gRPC calls: arbitrary bytes as the request message of any method,
//! through tonic's client with a pass-through codec.

use bytes::{Buf, BufMut};
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic::codegen::http::uri::PathAndQuery;
use tonic::transport::Channel;
use tonic::Status;

/// Bytes in, bytes out.
#[derive(Clone, Copy, Debug, Default)]
pub struct RawCodec;

/// Encoder half of [`RawCodec`].
#[derive(Debug, Default)]
pub struct RawEncoder;
/// Decoder half of [`RawCodec`].
#[derive(Debug, Default)]
pub struct RawDecoder;

impl Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawEncoder;
    type Decoder = RawDecoder;
    fn encoder(&mut self) -> RawEncoder {
        RawEncoder
    }
    fn decoder(&mut self) -> RawDecoder {
        RawDecoder
    }
}

impl Encoder for RawEncoder {
    type Item = Vec<u8>;
    type Error = Status;
    fn encode(&mut self, item: Vec<u8>, dst: &mut EncodeBuf<'_>) -> Result<(), Status> {
        dst.put_slice(&item);
        Ok(())
    }
}

impl Decoder for RawDecoder {
    type Item = Vec<u8>;
    type Error = Status;
    fn decode(&mut self, src: &mut DecodeBuf<'_>) -> Result<Option<Vec<u8>>, Status> {
        Ok(Some(src.copy_to_bytes(src.remaining()).to_vec()))
    }
}

/// Sends `body` as the request of unary method `path` (e.g. "/uavsim.v1.Simulator/Step").
pub async fn unary(
    channel: &Channel,
    path: &'static str,
    body: Vec<u8>,
) -> Result<Vec<u8>, Status> {
    let mut g = tonic::client::Grpc::new(channel.clone());
    g.ready()
        .await
        .map_err(|e| Status::unavailable(e.to_string()))?;
    g.unary(
        tonic::Request::new(body),
        PathAndQuery::from_static(path),
        RawCodec,
    )
    .await
    .map(|r| r.into_inner())
}

/// The unary methods of the Simulator service.
pub const UNARY_METHODS: [&str; 9] = [
    "/uavsim.v1.Simulator/GetServerInfo",
    "/uavsim.v1.Simulator/CreateSession",
    "/uavsim.v1.Simulator/GetSession",
    "/uavsim.v1.Simulator/ListSessions",
    "/uavsim.v1.Simulator/CloseSession",
    "/uavsim.v1.Simulator/JoinSession",
    "/uavsim.v1.Simulator/LeaveSession",
    "/uavsim.v1.Simulator/Reset",
    "/uavsim.v1.Simulator/Step",
];
