//! A throw-away PKI generated per test with rcgen: a CA, a server leaf for
//! localhost / 127.0.0.1, a client leaf it signs, and a client leaf signed
//! by a second CA the server does not trust.

use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};

/// PEM strings of a fresh PKI.
pub struct Pki {
    pub ca_pem: String,
    pub server_cert_pem: String,
    pub server_key_pem: String,
    pub client_cert_pem: String,
    pub client_key_pem: String,
    pub rogue_client_cert_pem: String,
    pub rogue_client_key_pem: String,
}

fn ca(name: &str) -> CertifiedIssuer<'static, KeyPair> {
    let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
    p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    p.distinguished_name.push(DnType::CommonName, name);
    p.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    CertifiedIssuer::self_signed(p, KeyPair::generate().unwrap()).unwrap()
}

fn leaf(
    issuer: &CertifiedIssuer<'static, KeyPair>,
    names: &[&str],
    usage: ExtendedKeyUsagePurpose,
) -> (String, String) {
    let mut p =
        CertificateParams::new(names.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
    p.distinguished_name.push(
        DnType::CommonName,
        names.first().copied().unwrap_or("client"),
    );
    p.extended_key_usages = vec![usage];
    let key = KeyPair::generate().unwrap();
    let cert = p.signed_by(&key, issuer).unwrap();
    (cert.pem(), key.serialize_pem())
}

/// A fresh PKI.
pub fn pki() -> Pki {
    let ca1 = ca("uavsim test CA");
    let ca2 = ca("some other CA");
    let (server_cert_pem, server_key_pem) = leaf(
        &ca1,
        &["localhost", "127.0.0.1"],
        ExtendedKeyUsagePurpose::ServerAuth,
    );
    let (client_cert_pem, client_key_pem) =
        leaf(&ca1, &["trainer-1"], ExtendedKeyUsagePurpose::ClientAuth);
    let (rogue_client_cert_pem, rogue_client_key_pem) =
        leaf(&ca2, &["intruder"], ExtendedKeyUsagePurpose::ClientAuth);
    Pki {
        ca_pem: ca1.pem(),
        server_cert_pem,
        server_key_pem,
        client_cert_pem,
        client_key_pem,
        rogue_client_cert_pem,
        rogue_client_key_pem,
    }
}
