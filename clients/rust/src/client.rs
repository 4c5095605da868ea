//! Connecting: [`ClientOptions`], the bearer-token interceptor and [`Client`].

use std::time::Duration;

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Channel, Endpoint};

use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;

use crate::error::{Error, Result};
use crate::session::Session;
use crate::types::{ServerInfo, SessionConfig, SessionInfo};

/// The tonic client type the crate wraps (a channel with the auth
/// interceptor), for callers who need a raw RPC the typed API lacks.
pub type RawClient = SimulatorClient<InterceptedService<Channel, AuthInterceptor>>;

/// TLS settings for [`ClientOptions::tls`].
///
/// TLS needs the crate's `tls` feature (tonic's `tls-ring`: rustls with the
/// ring provider); without it, connecting with TLS options set fails with
/// [`Error::InvalidArgument`]. The address must then use `https://`.
#[derive(Clone, Debug, Default)]
pub struct TlsOptions {
    /// PEM of the CA certificate(s) that sign the server's certificate.
    /// Without it, no roots are trusted (this crate enables no system or
    /// webpki roots, to keep its build small).
    pub ca_certificate_pem: Option<Vec<u8>>,
    /// The name to verify the server's certificate against (default: the
    /// address's host).
    pub domain_name: Option<String>,
    /// A client certificate and key, both PEM, for mutual TLS.
    pub client_identity_pem: Option<(Vec<u8>, Vec<u8>)>,
}

/// How to connect. `ClientOptions::default()` is a plain-text connection
/// without a token.
///
/// ```
/// use std::time::Duration;
/// use uavsim_client::ClientOptions;
/// let opts = ClientOptions::default()
///     .bearer_token("s3cret")
///     .connect_timeout(Duration::from_secs(2));
/// assert_eq!(opts.bearer_token.as_deref(), Some("s3cret"));
/// ```
#[derive(Clone, Debug)]
pub struct ClientOptions {
    /// A token sent as `authorization: Bearer <token>` metadata on every
    /// call.
    pub bearer_token: Option<String>,
    /// TLS settings; `None` is plain text (`http://`).
    pub tls: Option<TlsOptions>,
    /// How long connecting may take (default 10 s).
    pub connect_timeout: Option<Duration>,
    /// A timeout for every unary call (default none: a two-agent step may
    /// wait up to the server's barrier deadline). Step streams are not cut.
    pub request_timeout: Option<Duration>,
    /// Largest response accepted, bytes (default 256 MiB; tonic's own
    /// default of 4 MiB is too small for large N).
    pub max_decoding_message_size: usize,
    /// Largest request sent, bytes (default 256 MiB).
    pub max_encoding_message_size: usize,
    /// Queue depth of a step stream's outgoing requests (default 64).
    pub stream_buffer: usize,
}

impl Default for ClientOptions {
    fn default() -> Self {
        Self {
            bearer_token: None,
            tls: None,
            connect_timeout: Some(Duration::from_secs(10)),
            request_timeout: None,
            max_decoding_message_size: 256 << 20,
            max_encoding_message_size: 256 << 20,
            stream_buffer: 64,
        }
    }
}

impl ClientOptions {
    /// Sets the bearer token.
    pub fn bearer_token(mut self, token: impl Into<String>) -> Self {
        self.bearer_token = Some(token.into());
        self
    }
    /// Sets TLS options (needs the `tls` feature).
    pub fn tls(mut self, tls: TlsOptions) -> Self {
        self.tls = Some(tls);
        self
    }
    /// Sets the connect timeout.
    pub fn connect_timeout(mut self, timeout: Duration) -> Self {
        self.connect_timeout = Some(timeout);
        self
    }
    /// Sets a timeout for unary calls.
    pub fn request_timeout(mut self, timeout: Duration) -> Self {
        self.request_timeout = Some(timeout);
        self
    }
}

/// Adds `authorization: Bearer <token>` to every request when a token is
/// set; passes requests through untouched otherwise.
#[derive(Clone, Debug, Default)]
pub struct AuthInterceptor {
    header: Option<MetadataValue<Ascii>>,
}

impl AuthInterceptor {
    /// An interceptor for `token` (`None`: no header). Fails when the token
    /// is not valid header text.
    pub fn new(token: Option<&str>) -> Result<Self> {
        let header = token
            .map(|t| {
                format!("Bearer {t}")
                    .parse::<MetadataValue<Ascii>>()
                    .map_err(|_| {
                        Error::InvalidArgument("bearer token is not valid header text".into())
                    })
            })
            .transpose()?;
        Ok(Self { header })
    }
}

impl tonic::service::Interceptor for AuthInterceptor {
    fn call(
        &mut self,
        mut req: tonic::Request<()>,
    ) -> std::result::Result<tonic::Request<()>, tonic::Status> {
        if let Some(h) = &self.header {
            req.metadata_mut().insert("authorization", h.clone());
        }
        Ok(req)
    }
}

/// A connection to a uavsim server. Cheap to clone: clones share one HTTP/2
/// connection, and every handle ([`Session`], [`Agent`](crate::Agent)) holds
/// one.
///
/// ```no_run
/// # async fn demo() -> uavsim_client::Result<()> {
/// use uavsim_client::{Client, Role, Scenario, SessionConfig};
/// let client = Client::connect("127.0.0.1:50051").await?;
/// let session = client.create_session(SessionConfig::new(Scenario::FlyToPoint).num_worlds(8)).await?;
/// let agent = session.join(Role::Evader).await?;
/// let first = agent.reset(None, None).await?;
/// let out = agent.step(&vec![0.6; 8 * 2]).await?;
/// println!("{} -> {:?}", first.observations.len(), out.rewards);
/// session.close().await?;
/// # Ok(()) }
/// ```
#[derive(Clone, Debug)]
pub struct Client {
    raw: RawClient,
    options: ClientOptions,
}

/// Turns `host:port` into `http://host:port` (or `https://` with TLS);
/// leaves an address with a scheme alone.
pub(crate) fn normalize_addr(addr: &str, tls: bool) -> String {
    if addr.contains("://") {
        addr.to_string()
    } else if tls {
        format!("https://{addr}")
    } else {
        format!("http://{addr}")
    }
}

impl Client {
    /// Connects in plain text to `addr` (`host:port` or `http://host:port`).
    pub async fn connect(addr: impl AsRef<str>) -> Result<Self> {
        Self::connect_with(addr, ClientOptions::default()).await
    }

    /// Connects to `addr` with `options`.
    pub async fn connect_with(addr: impl AsRef<str>, options: ClientOptions) -> Result<Self> {
        let uri = normalize_addr(addr.as_ref(), options.tls.is_some());
        let mut endpoint = Endpoint::from_shared(uri.clone())
            .map_err(|e| Error::InvalidArgument(format!("address {uri:?}: {e}")))?
            .tcp_nodelay(true);
        if let Some(t) = options.connect_timeout {
            endpoint = endpoint.connect_timeout(t);
        }
        if let Some(t) = options.request_timeout {
            endpoint = endpoint.timeout(t);
        }
        if let Some(tls) = &options.tls {
            endpoint = apply_tls(endpoint, tls)?;
        }
        let channel = endpoint.connect().await?;
        Self::from_channel(channel, options)
    }

    /// Wraps an existing channel (e.g. one made with a custom connector).
    /// The channel's own TLS and timeouts apply; `options` supplies the
    /// token, message-size caps and stream buffer.
    pub fn from_channel(channel: Channel, options: ClientOptions) -> Result<Self> {
        let interceptor = AuthInterceptor::new(options.bearer_token.as_deref())?;
        let raw = SimulatorClient::with_interceptor(channel, interceptor)
            .max_decoding_message_size(options.max_decoding_message_size)
            .max_encoding_message_size(options.max_encoding_message_size);
        Ok(Self { raw, options })
    }

    /// The underlying tonic client.
    pub fn raw(&self) -> RawClient {
        self.raw.clone()
    }

    /// The options this client was made with.
    pub fn options(&self) -> &ClientOptions {
        &self.options
    }

    /// Protocol version, capabilities and limits of the server.
    pub async fn server_info(&self) -> Result<ServerInfo> {
        let r = self
            .raw()
            .get_server_info(pb::GetServerInfoRequest {})
            .await?;
        r.into_inner().try_into()
    }

    /// Creates a session. Every world awaits its first reset: join, then
    /// reset, then step.
    pub async fn create_session(&self, config: SessionConfig) -> Result<Session> {
        let r = self
            .raw()
            .create_session(config.to_request())
            .await?
            .into_inner();
        let spec = crate::types::spec_required(r.spec, "create session")?;
        Ok(Session::new(self.clone(), r.session_id, spec))
    }

    /// A handle on an existing session (e.g. one another process created),
    /// fetching its spec. NOT_FOUND when there is no such session.
    pub async fn open_session(&self, session_id: impl Into<String>) -> Result<Session> {
        let id = session_id.into();
        let info = self.get_session(&id).await?;
        Ok(Session::new(self.clone(), id, info.spec))
    }

    /// Describes one session.
    pub async fn get_session(&self, session_id: &str) -> Result<SessionInfo> {
        let r = self
            .raw()
            .get_session(pb::GetSessionRequest {
                session_id: session_id.to_string(),
            })
            .await?;
        r.into_inner().try_into()
    }

    /// Lists the live sessions.
    pub async fn list_sessions(&self) -> Result<Vec<SessionInfo>> {
        let r = self.raw().list_sessions(pb::ListSessionsRequest {}).await?;
        r.into_inner()
            .sessions
            .into_iter()
            .map(TryInto::try_into)
            .collect()
    }

    /// Closes a session by id. Agents waiting in a tick get ABORTED.
    pub async fn close_session(&self, session_id: &str) -> Result<()> {
        self.raw()
            .close_session(pb::CloseSessionRequest {
                session_id: session_id.to_string(),
            })
            .await?;
        Ok(())
    }
}

#[cfg(feature = "tls")]
fn apply_tls(endpoint: Endpoint, tls: &TlsOptions) -> Result<Endpoint> {
    use tonic::transport::{Certificate, ClientTlsConfig, Identity};
    let mut cfg = ClientTlsConfig::new();
    if let Some(ca) = &tls.ca_certificate_pem {
        cfg = cfg.ca_certificate(Certificate::from_pem(ca));
    }
    if let Some(d) = &tls.domain_name {
        cfg = cfg.domain_name(d.clone());
    }
    if let Some((cert, key)) = &tls.client_identity_pem {
        cfg = cfg.identity(Identity::from_pem(cert, key));
    }
    Ok(endpoint.tls_config(cfg)?)
}

#[cfg(not(feature = "tls"))]
fn apply_tls(_endpoint: Endpoint, _tls: &TlsOptions) -> Result<Endpoint> {
    Err(Error::InvalidArgument(
        "TLS requested but uavsim-client was built without its `tls` feature".into(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic::service::Interceptor;

    #[test]
    fn interceptor_adds_bearer() {
        let mut i = AuthInterceptor::new(Some("abc")).unwrap();
        let req = i.call(tonic::Request::new(())).unwrap();
        assert_eq!(req.metadata().get("authorization").unwrap(), "Bearer abc");
        let mut none = AuthInterceptor::new(None).unwrap();
        assert!(none
            .call(tonic::Request::new(()))
            .unwrap()
            .metadata()
            .get("authorization")
            .is_none());
        assert_eq!(
            AuthInterceptor::new(Some("bad\ntoken")).unwrap_err().code(),
            tonic::Code::InvalidArgument
        );
    }

    #[test]
    fn addresses() {
        assert_eq!(normalize_addr("127.0.0.1:1", false), "http://127.0.0.1:1");
        assert_eq!(normalize_addr("h:1", true), "https://h:1");
        assert_eq!(normalize_addr("http://h:1", true), "http://h:1");
    }
}
