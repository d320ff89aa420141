//! A DDS Security keystore for a run, in the layout of ROS 2's SROS2 (`ros2 security
//! create_keystore` / `create_enclave`), written with OpenSSL.
//!
//! ```text
//! <keystore>/public/ca.cert.pem, identity_ca.cert.pem, permissions_ca.cert.pem   (one CA)
//! <keystore>/private/ca.key.pem, identity_ca.key.pem, permissions_ca.key.pem     (its key)
//! <keystore>/enclaves/governance.xml, governance.p7s
//! <keystore>/enclaves/<enclave>/cert.pem, key.pem, identity_ca.cert.pem,
//!                               permissions_ca.cert.pem, governance.p7s,
//!                               permissions.xml, permissions.p7s
//! ```
//!
//! The scheme is the OMG DDS Security 1.1 builtin plugins (DDS:Auth:PKI-DH, DDS:Access:Permissions,
//! DDS:Crypto:AES-GCM-GMAC), as RustDDS implements them:
//! * one certificate authority (an EC prime256v1 key, self-signed X.509 v3, SHA-256) serves as the
//!   identity CA and the permissions CA, as SROS2 does by default;
//! * each enclave (by default one per node role: `/dumpsim/dem`, `/dumpsim/fluid`,
//!   `/dumpsim/recorder`) gets its own EC key and a certificate for the subject
//!   `CN=<enclave>,O=dumpsim` signed by the CA; the private key is stored without a password
//!   (RustDDS 0.15 cannot read encrypted identity keys);
//! * the governance document makes every domain (0–232) closed: no unauthenticated participant,
//!   join access control on; whole RTPS messages encrypted (`rtps_protection_kind` ENCRYPT), and
//!   discovery, liveliness and every topic's submessages (`metadata_protection_kind`) encrypted.
//!   SROS2's default governance only signs whole messages; RustDDS 0.15.1 then still sends the
//!   topic names and type names of its discovery in plain text (seen on the wire, and the test
//!   `tests/suite/secured_runs_refuse_strangers.rs` checks that they no longer cross). The payload is not
//!   encrypted a second time (`data_protection_kind` NONE: it travels inside the encrypted
//!   submessage), because RustDDS 0.15.1 cannot read an encrypted payload that was fragmented
//!   ("DataFrag serializedData length … exceeds fragmentsInSubmessage × fragmentSize"), and the
//!   grain states of a run are fragmented;
//! * each enclave's permissions grant its subject publishing and subscribing on every topic of
//!   every domain (`*`) until the CA expires — membership of the run is the certificate;
//! * governance and permissions are S/MIME documents signed by the CA (PKCS#7, detached, `text`
//!   flag: what `openssl smime -sign -text` writes and the RustDDS access-control plugin reads).

use openssl::asn1::Asn1Time;
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::{BasicConstraints, KeyUsage};
use openssl::x509::{X509Name, X509NameBuilder, X509};
use std::path::{Path, PathBuf};

/// The enclaves a run's nodes use unless told otherwise, one per role.
pub const DEFAULT_ENCLAVES: &[&str] = &["/dumpsim/dem", "/dumpsim/fluid", "/dumpsim/recorder"];

/// How long the CA and the certificates are valid (days).
const VALID_DAYS: u32 = 3650;

/// Errors of keystore creation.
#[derive(Debug, thiserror::Error)]
pub enum KeystoreError {
    /// The folder already holds a keystore (it is never overwritten: its keys may be in use).
    #[error(
        "{0} already holds a keystore (public/ca.cert.pem); choose another folder or remove it"
    )]
    Exists(PathBuf),
    /// An enclave name that is not an absolute path of plain components.
    #[error("enclave name `{0}`: must be an absolute path of letters, digits, `_` and `-`, e.g. /dumpsim/dem")]
    BadEnclave(String),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// OpenSSL refused an operation (key generation, signing).
    #[error("OpenSSL: {0}")]
    Ssl(#[from] openssl::error::ErrorStack),
}

/// What [`create`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Created {
    /// The keystore root.
    pub root: PathBuf,
    /// The enclave folders, in the order asked.
    pub enclaves: Vec<PathBuf>,
}

/// The folder of `enclave` in the keystore `root` (`<root>/enclaves/<enclave>`).
pub fn enclave_dir(root: &Path, enclave: &str) -> PathBuf {
    root.join("enclaves").join(enclave.trim_start_matches('/'))
}

/// Checks an enclave name: `/a/b` with components of letters, digits, `_` and `-`.
pub fn check_enclave(enclave: &str) -> Result<(), KeystoreError> {
    let ok = enclave.len() <= 200
        && enclave.strip_prefix('/').is_some_and(|rest| {
            rest.split('/').all(|c| {
                !c.is_empty()
                    && c.chars()
                        .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
            })
        });
    if ok {
        Ok(())
    } else {
        Err(KeystoreError::BadEnclave(enclave.to_string()))
    }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), KeystoreError> {
    let io = |source| KeystoreError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| KeystoreError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    std::fs::write(path, bytes).map_err(io)
}

/// Writes a private key, readable by its owner only from the moment the file exists.
fn write_private(path: &Path, bytes: &[u8]) -> Result<(), KeystoreError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| KeystoreError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .and_then(|mut f| f.write_all(bytes))
        .map_err(|source| KeystoreError::Io {
            path: path.to_path_buf(),
            source,
        })
}

fn read(path: &Path) -> Result<Vec<u8>, KeystoreError> {
    std::fs::read(path).map_err(|source| KeystoreError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn ec_key() -> Result<PKey<Private>, KeystoreError> {
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1)?;
    Ok(PKey::from_ec_key(EcKey::generate(&group)?)?)
}

fn name(common: &str) -> Result<X509Name, KeystoreError> {
    let mut n = X509NameBuilder::new()?;
    // O then CN, so that the RFC 4514 string (last RDN first) is `CN=…,O=dumpsim`, the subject
    // the permissions grant.
    n.append_entry_by_nid(Nid::ORGANIZATIONNAME, "dumpsim")?;
    n.append_entry_by_nid(Nid::COMMONNAME, common)?;
    Ok(n.build())
}

/// A certificate for `subject` with `key`, signed by `issuer` (`None`: self-signed CA).
fn certificate(
    subject: &str,
    key: &PKey<Private>,
    issuer: Option<(&X509, &PKey<Private>)>,
) -> Result<X509, KeystoreError> {
    let mut b = X509::builder()?;
    b.set_version(2)?;
    let mut serial = BigNum::new()?;
    serial.rand(63, MsbOption::MAYBE_ZERO, false)?;
    let serial = serial.to_asn1_integer()?;
    b.set_serial_number(&serial)?;
    let subject_name = name(subject)?;
    b.set_subject_name(&subject_name)?;
    b.set_pubkey(key)?;
    let (from, to) = (
        Asn1Time::days_from_now(0)?,
        Asn1Time::days_from_now(VALID_DAYS)?,
    );
    b.set_not_before(&from)?;
    b.set_not_after(&to)?;
    match issuer {
        None => {
            b.set_issuer_name(&subject_name)?;
            b.append_extension(BasicConstraints::new().critical().ca().build()?)?;
            b.append_extension(
                KeyUsage::new()
                    .critical()
                    .key_cert_sign()
                    .crl_sign()
                    .digital_signature()
                    .build()?,
            )?;
            b.sign(key, MessageDigest::sha256())?;
        }
        Some((ca, ca_key)) => {
            b.set_issuer_name(ca.subject_name())?;
            b.append_extension(BasicConstraints::new().critical().build()?)?;
            b.append_extension(
                KeyUsage::new()
                    .critical()
                    .digital_signature()
                    .key_agreement()
                    .build()?,
            )?;
            b.sign(ca_key, MessageDigest::sha256())?;
        }
    }
    Ok(b.build())
}

/// `document` as an S/MIME message signed by the CA (PKCS#7 detached, text).
fn signed(document: &str, ca: &X509, ca_key: &PKey<Private>) -> Result<Vec<u8>, KeystoreError> {
    let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
    let no_extra_certs: Stack<X509> = Stack::new()?;
    let p7 = Pkcs7::sign(ca, ca_key, &no_extra_certs, document.as_bytes(), flags)?;
    Ok(p7.to_smime(document.as_bytes(), flags)?)
}

/// The governance document: every domain closed and encrypted (see the module docs).
pub fn governance_xml() -> String {
    r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>232</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    .to_string()
}

/// The permissions of `enclave`: its subject may publish and subscribe on every topic of every
/// domain while its certificate is valid.
pub fn permissions_xml(enclave: &str, not_before: &str, not_after: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{enclave}">
      <subject_name>CN={enclave},O=dumpsim</subject_name>
      <validity>
        <not_before>{not_before}</not_before>
        <not_after>{not_after}</not_after>
      </validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
        <publish><topics><topic>*</topic></topics></publish>
        <subscribe><topics><topic>*</topic></topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#
    )
}

/// The validity window of the permissions, as `YYYY-MM-DDThh:mm:ss` (UTC), from now (one day
/// back, for clocks a little behind) to the end of the certificates' validity.
fn validity_window() -> (String, String) {
    let now = crate::calendar::now_unix();
    let day = 86_400;
    (
        utc_date(now - day),
        utc_date(now + i64::from(VALID_DAYS) * day),
    )
}

/// `YYYY-MM-DDThh:mm:ss` of a Unix time (UTC).
fn utc_date(unix: i64) -> String {
    let c = crate::calendar::civil(unix);
    format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}",
        c.year, c.month, c.day, c.hour, c.minute, c.second
    )
}

/// Creates a keystore at `root` with a new CA and one enclave per name of `enclaves`. Refuses a
/// folder that already holds a keystore.
pub fn create(root: &Path, enclaves: &[&str]) -> Result<Created, KeystoreError> {
    for e in enclaves {
        check_enclave(e)?;
    }
    if root.join("public/ca.cert.pem").exists() {
        return Err(KeystoreError::Exists(root.to_path_buf()));
    }
    let ca_key = ec_key()?;
    let ca = certificate("dumpsim keystore CA", &ca_key, None)?;
    let ca_pem = ca.to_pem()?;
    let key_pem = ca_key.private_key_to_pem_pkcs8()?;
    for n in ["ca", "identity_ca", "permissions_ca"] {
        write(&root.join(format!("public/{n}.cert.pem")), &ca_pem)?;
        write_private(&root.join(format!("private/{n}.key.pem")), &key_pem)?;
    }
    let gov = governance_xml();
    let gov_p7s = signed(&gov, &ca, &ca_key)?;
    write(&root.join("enclaves/governance.xml"), gov.as_bytes())?;
    write(&root.join("enclaves/governance.p7s"), &gov_p7s)?;
    let mut made = Vec::new();
    for e in enclaves {
        made.push(add_enclave_with(root, e, &ca, &ca_key, &gov_p7s)?);
    }
    Ok(Created {
        root: root.to_path_buf(),
        enclaves: made,
    })
}

/// Adds an enclave to the keystore at `root`, signed by its CA (e.g. for a swapped fluid node
/// that should run under its own identity).
pub fn add_enclave(root: &Path, enclave: &str) -> Result<PathBuf, KeystoreError> {
    check_enclave(enclave)?;
    let ca = X509::from_pem(&read(&root.join("public/permissions_ca.cert.pem"))?)?;
    let ca_key = PKey::private_key_from_pem(&read(&root.join("private/permissions_ca.key.pem"))?)?;
    let gov_p7s = read(&root.join("enclaves/governance.p7s"))?;
    add_enclave_with(root, enclave, &ca, &ca_key, &gov_p7s)
}

fn add_enclave_with(
    root: &Path,
    enclave: &str,
    ca: &X509,
    ca_key: &PKey<Private>,
    gov_p7s: &[u8],
) -> Result<PathBuf, KeystoreError> {
    let dir = enclave_dir(root, enclave);
    let key = ec_key()?;
    let cert = certificate(enclave, &key, Some((ca, ca_key)))?;
    let ca_pem = ca.to_pem()?;
    let (from, to) = validity_window();
    let perms = permissions_xml(enclave, &from, &to);
    write(&dir.join("cert.pem"), &cert.to_pem()?)?;
    write_private(&dir.join("key.pem"), &key.private_key_to_pem_pkcs8()?)?;
    write(&dir.join("identity_ca.cert.pem"), &ca_pem)?;
    write(&dir.join("permissions_ca.cert.pem"), &ca_pem)?;
    write(&dir.join("governance.p7s"), gov_p7s)?;
    write(&dir.join("permissions.xml"), perms.as_bytes())?;
    write(&dir.join("permissions.p7s"), &signed(&perms, ca, ca_key)?)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permission_dates_are_in_the_xml_schema_form() {
        // `date -u -d @1700000000` is 2023-11-14 22:13:20.
        assert_eq!(utc_date(1_700_000_000), "2023-11-14T22:13:20");
    }

    #[test]
    fn enclave_names_are_absolute_paths_of_plain_components() {
        assert!(check_enclave("/dumpsim/dem").is_ok());
        assert!(check_enclave("/a_b-c/9").is_ok());
        for bad in [
            "dumpsim/dem",
            "/",
            "/a//b",
            "/../x",
            "/a/./b",
            "/a b",
            "/a/",
        ] {
            assert!(check_enclave(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn enclave_certificates_verify_against_the_ca_and_documents_carry_its_signature() {
        let root =
            std::env::temp_dir().join(format!("dumpsim-keystore-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let made = create(&root, &["/dumpsim/dem", "/x/fluid"]).unwrap();
        assert_eq!(made.enclaves[1], root.join("enclaves/x/fluid"));
        let ca = X509::from_pem(&std::fs::read(root.join("public/ca.cert.pem")).unwrap()).unwrap();
        for dir in &made.enclaves {
            let cert = X509::from_pem(&std::fs::read(dir.join("cert.pem")).unwrap()).unwrap();
            assert!(cert.verify(&ca.public_key().unwrap()).unwrap());
            let key =
                PKey::private_key_from_pem(&std::fs::read(dir.join("key.pem")).unwrap()).unwrap();
            assert!(cert.public_key().unwrap().public_eq(&key));
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.join("key.pem"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "key.pem is readable by others: {mode:o}");
            // The permissions document verifies against the CA and says what the XML says.
            let smime = std::fs::read(dir.join("permissions.p7s")).unwrap();
            let (p7, content) = Pkcs7::from_smime(&smime).unwrap();
            let mut store = openssl::x509::store::X509StoreBuilder::new().unwrap();
            store.add_cert(ca.clone()).unwrap();
            let mut out = Vec::new();
            p7.verify(
                &Stack::new().unwrap(),
                &store.build(),
                content.as_deref(),
                Some(&mut out),
                Pkcs7Flags::TEXT,
            )
            .unwrap();
            let xml = std::fs::read_to_string(dir.join("permissions.xml")).unwrap();
            assert_eq!(String::from_utf8(out).unwrap().replace('\r', ""), xml);
        }
        // A keystore is never overwritten.
        assert!(matches!(
            create(&root, &["/dumpsim/dem"]),
            Err(KeystoreError::Exists(_))
        ));
        let added = add_enclave(&root, "/guest/fluid").unwrap();
        let cert = X509::from_pem(&std::fs::read(added.join("cert.pem")).unwrap()).unwrap();
        assert!(cert.verify(&ca.public_key().unwrap()).unwrap());
        let _ = std::fs::remove_dir_all(&root);
    }
}
