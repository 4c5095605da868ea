//! The codec the generated client and server use: prost's, except that a
//! request the server cannot decode is the client's fault (INVALID_ARGUMENT),
//! while a reply the client cannot decode stays INTERNAL, as with prost's own
//! codec. Which is which follows from the decoded message type ([`Wire`]).

use std::marker::PhantomData;

use tonic::codec::{BufferSettings, Codec, DecodeBuf, Decoder};
use tonic::Status;
use tonic_prost::{ProstCodec, ProstDecoder};

/// Which side of an RPC a message is: what a decode failure of it means.
pub trait Wire {
    /// True for messages clients send (a server decodes them).
    const IS_REQUEST: bool;
}

/// prost's codec with [`Wire`]-aware decode errors.
#[derive(Debug, Clone)]
pub struct UavsimCodec<T, U>(PhantomData<(T, U)>);

impl<T, U> Default for UavsimCodec<T, U> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

/// The decoder of [`UavsimCodec`].
#[derive(Debug)]
pub struct UavsimDecoder<U> {
    inner: ProstDecoder<U>,
}

impl<T, U> Codec for UavsimCodec<T, U>
where
    T: prost::Message + Send + 'static,
    U: prost::Message + Default + Wire + Send + 'static,
{
    type Encode = T;
    type Decode = U;
    type Encoder = <ProstCodec<T, U> as Codec>::Encoder;
    type Decoder = UavsimDecoder<U>;

    fn encoder(&mut self) -> Self::Encoder {
        ProstCodec::<T, U>::default().encoder()
    }

    fn decoder(&mut self) -> Self::Decoder {
        UavsimDecoder {
            inner: ProstCodec::<(), U>::default().decoder(),
        }
    }
}

impl<U> Decoder for UavsimDecoder<U>
where
    U: prost::Message + Default + Wire + Send + 'static,
{
    type Item = U;
    type Error = Status;

    fn decode(&mut self, buf: &mut DecodeBuf<'_>) -> Result<Option<U>, Status> {
        self.inner.decode(buf).map_err(|s| {
            if U::IS_REQUEST {
                Status::invalid_argument(format!(
                    "the request is not a valid message: {}",
                    s.message()
                ))
            } else {
                s
            }
        })
    }

    fn buffer_settings(&self) -> BufferSettings {
        self.inner.buffer_settings()
    }
}
