//! A cell's certificates for TLS links: one certificate authority (`ca.pem`, `ca.key`) and, per
//! identity, a certificate signed by it whose common name is the identity (`<identity>.pem`,
//! `<identity>.key`). With mutual TLS every link proves both ends' identities, and the access
//! control's subjects name them (`cert_common_names`). `tellegen certs` runs [`issue`].

use std::io::Write;
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};

use crate::{Error, Result};

/// The identities of a set and its tools: each process presents the one of its role.
pub const ROLES: [&str; 9] = [
    "launcher", "bridge", "torque", "planner", "monitor", "mirror", "replay", "cli", "router",
];

/// What [`issue`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Issued {
    /// Whether the certificate authority was made now (else an existing one signed).
    pub new_authority: bool,
    /// The certificates written, one per identity.
    pub certificates: Vec<PathBuf>,
}

/// An identity is a file stem and a common name: 1-64 of `a-z 0-9 _ -`.
pub fn check_identity(identity: &str) -> Result<()> {
    let ok = (1..=64).contains(&identity.len())
        && identity
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(Error::Identity(identity.to_owned()))
    }
}

/// Write a certificate for each of `identities` into `dir`, valid for `days` days and for the
/// host names or addresses `hosts` (what a connecting process checks a listener against). The
/// certificates are signed by `dir/ca.pem` with `dir/ca.key` when those exist, else by a new
/// authority written there first. An identity whose certificate exists is an error: nothing is
/// overwritten.
pub fn issue(dir: &Path, identities: &[String], hosts: &[String], days: u32) -> Result<Issued> {
    let fail = |file: &Path, e: &dyn std::fmt::Display| Error::CertificateFile {
        file: file.to_owned(),
        why: e.to_string(),
    };
    if identities.is_empty() {
        return Err(Error::NothingToIssue);
    }
    if hosts.is_empty() {
        return Err(Error::NoHost);
    }
    if let Some(h) = hosts
        .iter()
        .find(|h| h.is_empty() || h.contains(|c: char| c.is_whitespace() || c == '/'))
    {
        return Err(Error::Host(h.clone()));
    }
    for i in identities {
        check_identity(i)?;
        let (pem, _) = identity_files(dir, i);
        if pem.exists() {
            return Err(fail(&pem, &"exists (remove it to issue it again)"));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| fail(dir, &e))?;
    let now = time::OffsetDateTime::now_utc();
    let until = now + time::Duration::days(i64::from(days));
    let (ca_pem, ca_key) = authority_files(dir);
    let new_authority = !ca_pem.exists();
    let issuer = if new_authority {
        let key = KeyPair::generate().map_err(|e| fail(&ca_key, &e))?;
        let mut params = CertificateParams::default();
        params.distinguished_name = name("tellegen cell authority");
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::CrlSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        (params.not_before, params.not_after) = (now, until);
        let cert = params.self_signed(&key).map_err(|e| fail(&ca_pem, &e))?;
        write(&ca_key, &key.serialize_pem(), true)?;
        write(&ca_pem, &cert.pem(), false)?;
        Issuer::new(params, key)
    } else {
        let read = |f: &Path| std::fs::read_to_string(f).map_err(|e| fail(f, &e));
        let key = KeyPair::from_pem(&read(&ca_key)?).map_err(|e| fail(&ca_key, &e))?;
        Issuer::from_ca_cert_pem(&read(&ca_pem)?, key).map_err(|e| fail(&ca_pem, &e))?
    };
    let mut certificates = Vec::new();
    for i in identities {
        let (pem, key_file) = identity_files(dir, i);
        let mut params = CertificateParams::new(hosts.to_vec()).map_err(|e| fail(&pem, &e))?;
        params.distinguished_name = name(i);
        params.key_usages = vec![
            KeyUsagePurpose::DigitalSignature,
            KeyUsagePurpose::KeyEncipherment,
        ];
        // every process both listens and connects
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        (params.not_before, params.not_after) = (now, until);
        let key = KeyPair::generate().map_err(|e| fail(&key_file, &e))?;
        let cert = params
            .signed_by(&key, &issuer)
            .map_err(|e| fail(&pem, &e))?;
        write(&key_file, &key.serialize_pem(), true)?;
        write(&pem, &cert.pem(), false)?;
        certificates.push(pem);
    }
    Ok(Issued {
        new_authority,
        certificates,
    })
}

/// The files of `identity` in a cell's directory: (certificate, private key).
pub fn identity_files(dir: &Path, identity: &str) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("{identity}.pem")),
        dir.join(format!("{identity}.key")),
    )
}

/// The authority's files in a cell's directory: (certificate, private key).
pub fn authority_files(dir: &Path) -> (PathBuf, PathBuf) {
    (dir.join("ca.pem"), dir.join("ca.key"))
}

fn name(common_name: &str) -> DistinguishedName {
    let mut n = DistinguishedName::new();
    n.push(DnType::CommonName, common_name);
    n
}

/// Write a new file; private keys readable by their owner only.
fn write(path: &Path, text: &str, private: bool) -> Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    if private {
        o.mode(0o600);
    }
    o.open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| Error::CertificateFile {
            file: path.to_owned(),
            why: e.to_string(),
        })
}
