//! SROS2: DDS-Security the way ROS 2 configures it. The environment
//! (`ROS_SECURITY_ENABLE`, `ROS_SECURITY_STRATEGY`, `ROS_SECURITY_KEYSTORE`,
//! `ROS_SECURITY_ENCLAVE_OVERRIDE`) and the `--enclave` option (as
//! `--ros-args --enclave`) resolved to an enclave directory of a keystore
//! (`KEYSTORE/enclaves/ENCLAVE`, as `ros2 security create_enclave` lays it out), the
//! enclave's six files validated, and the ros2-client [`ContextOptions`] of a secure
//! participant (RustDDS's builtin plugins: PKI-DH, Access-Permissions, AES-GCM-GMAC).
//!
//! As rcl does: security is on only with `ROS_SECURITY_ENABLE=true` (exactly); the
//! strategy is Enforce only with `ROS_SECURITY_STRATEGY=Enforce` (exactly), anything
//! else is Permissive; the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE` when set and not
//! empty, else `--enclave`, else `/`. Enforce refuses to start without a valid enclave,
//! with an error that names the missing or invalid file; Permissive starts a plain
//! participant and says why. Without `ROS_SECURITY_ENABLE=true` nothing changes.
//!
//! The validation here runs before RustDDS sees the files, so that a bad file is named
//! (RustDDS's own errors do not always say which) and checked for what RustDDS does not
//! check at all: the validity period of the participant's certificate. RustDDS then
//! repeats its own checks when the participant is created.

use ros2_client::ContextOptions;
use std::path::{Path, PathBuf};

/// The files of an SROS2 enclave (rmw_dds_common's names), as RustDDS's
/// `with_ros_default_names` expects them.
pub const ENCLAVE_FILES: [&str; 6] = [
    IDENTITY_CA,
    CERT,
    KEY,
    GOVERNANCE,
    PERMISSIONS_CA,
    PERMISSIONS,
];
pub const IDENTITY_CA: &str = "identity_ca.cert.pem";
pub const CERT: &str = "cert.pem";
pub const KEY: &str = "key.pem";
pub const GOVERNANCE: &str = "governance.p7s";
pub const PERMISSIONS_CA: &str = "permissions_ca.cert.pem";
pub const PERMISSIONS: &str = "permissions.p7s";

/// Whether this build can run a secure participant (the `security` feature).
pub const SUPPORTED: bool = cfg!(feature = "security");

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Strategy {
    Enforce,
    #[default]
    Permissive,
}

/// The SROS2 variables of the environment.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SecurityEnv {
    /// `ROS_SECURITY_ENABLE=true`.
    pub enable: bool,
    pub strategy: Strategy,
    /// `ROS_SECURITY_KEYSTORE`, when set and not empty.
    pub keystore: Option<PathBuf>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`, when set and not empty.
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    pub fn from_env() -> SecurityEnv {
        SecurityEnv::from_lookup(|name| std::env::var(name).ok())
    }

    /// From any lookup of the variables (the tests pass a map).
    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> SecurityEnv {
        let non_empty = |name: &str| get(name).filter(|v| !v.is_empty());
        SecurityEnv {
            enable: get("ROS_SECURITY_ENABLE").as_deref() == Some("true"),
            strategy: if get("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce") {
                Strategy::Enforce
            } else {
                Strategy::Permissive
            },
            keystore: non_empty("ROS_SECURITY_KEYSTORE").map(PathBuf::from),
            enclave_override: non_empty("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        }
    }
}

/// A validated enclave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Enclave {
    /// The enclave's name, e.g. `/centroidal_planner`.
    pub name: String,
    /// `KEYSTORE/enclaves/NAME`.
    pub dir: PathBuf,
    /// The subject of its certificate, e.g. `CN=/centroidal_planner`.
    pub subject: String,
}

/// What a participant runs with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// `ROS_SECURITY_ENABLE` is not `true`: a plain participant, as without SROS2.
    Off,
    /// A secure participant with this enclave.
    Secure(Enclave),
    /// Permissive, and the enclave is not usable (the reason): a plain participant.
    Unsecured { reason: String },
}

impl Security {
    /// One line for the log, `None` when security is off.
    pub fn describe(&self) -> Option<String> {
        match self {
            Security::Off => None,
            Security::Secure(e) => Some(format!(
                "DDS-Security on (SROS2): enclave {} ({}), {}",
                e.name,
                e.subject,
                e.dir.display()
            )),
            Security::Unsecured { reason } => Some(format!(
                "ROS_SECURITY_STRATEGY is Permissive: starting WITHOUT DDS-Security: {reason}"
            )),
        }
    }

    pub fn is_secure(&self) -> bool {
        matches!(self, Security::Secure(_))
    }
}

/// The enclave's directory in a keystore: `KEYSTORE/enclaves/NAME` (NAME absolute).
pub fn enclave_dir(keystore: &Path, name: &str) -> PathBuf {
    keystore.join("enclaves").join(name.trim_start_matches('/'))
}

/// What a participant with `--enclave enclave_arg` runs with under `env`. Err only with
/// the Enforce strategy.
pub fn resolve(env: &SecurityEnv, enclave_arg: Option<&str>) -> Result<Security, String> {
    if !env.enable {
        return Ok(Security::Off);
    }
    let name = env
        .enclave_override
        .as_deref()
        .or(enclave_arg.filter(|a| !a.is_empty()))
        .unwrap_or("/");
    let source = if env.enclave_override.is_some() {
        "ROS_SECURITY_ENCLAVE_OVERRIDE"
    } else if enclave_arg.is_some() {
        "--enclave"
    } else {
        "the default enclave"
    };
    let found = find_enclave(env, name, source);
    match (found, env.strategy) {
        (Ok(enclave), _) => Ok(Security::Secure(enclave)),
        (Err(e), Strategy::Enforce) => Err(format!(
            "ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce: {e}"
        )),
        (Err(reason), Strategy::Permissive) => Ok(Security::Unsecured { reason }),
    }
}

fn find_enclave(env: &SecurityEnv, name: &str, source: &str) -> Result<Enclave, String> {
    if !SUPPORTED {
        return Err("this build has no DDS-Security (built without the `security` feature)".into());
    }
    let Some(keystore) = &env.keystore else {
        return Err("ROS_SECURITY_KEYSTORE is not set (the keystore's directory)".into());
    };
    if !name.starts_with('/') {
        return Err(format!(
            "enclave {name:?} ({source}): must be an absolute name, e.g. /centroidal_planner"
        ));
    }
    if name.split('/').any(|part| part == "..") {
        return Err(format!("enclave {name:?} ({source}): '..' is not allowed"));
    }
    let dir = enclave_dir(keystore, name);
    if !dir.is_dir() {
        return Err(format!(
            "enclave {name} ({source}): no directory {} in keystore {} (make one with scripts/sros2-keystore.sh or `ros2 security create_enclave`; choose it with --enclave or ROS_SECURITY_ENCLAVE_OVERRIDE)",
            dir.display(),
            keystore.display()
        ));
    }
    let checked = validate(&dir).map_err(|e| format!("enclave {name} ({source}): {e}"));
    checked.map(|subject| Enclave {
        name: name.to_string(),
        dir,
        subject,
    })
}

/// The ros2-client options of a participant on `domain_id` with `security`.
pub fn context_options(domain_id: u16, security: &Security) -> ContextOptions {
    let options = ContextOptions::new().domain_id(domain_id);
    match security {
        #[cfg(feature = "security")]
        Security::Secure(enclave) => options.enable_security(&enclave.dir, String::new()),
        _ => options,
    }
}

/// From the environment: what a participant with `--enclave enclave_arg` runs with,
/// logged (`log` gets the line, a warning when Permissive falls back) and its options.
pub fn context_options_from_env(
    domain_id: u16,
    enclave_arg: Option<&str>,
    log: &crate::Logger,
) -> Result<(ContextOptions, Security), String> {
    let security = resolve(&SecurityEnv::from_env(), enclave_arg)?;
    match &security {
        // As rcl: an enclave without ROS_SECURITY_ENABLE=true is ignored, silently.
        Security::Off => {}
        Security::Secure(_) => log.info(&security.describe().unwrap_or_default()),
        Security::Unsecured { .. } => log.warn(&security.describe().unwrap_or_default()),
    }
    Ok((context_options(domain_id, &security), security))
}

/// The enclave's files checked: each present and well-formed, the certificate signed by
/// the identity CA and within its validity, the key the certificate's, the governance
/// and permissions signed by the permissions CA, and a grant of the permissions for the
/// certificate's subject, valid now. Returns the subject (`CN=...`).
#[cfg(feature = "security")]
pub fn validate(dir: &Path) -> Result<String, String> {
    use openssl::asn1::Asn1Time;
    use openssl::pkey::PKey;
    use openssl::x509::X509;

    let read = |file: &str| -> Result<Vec<u8>, String> {
        let path = dir.join(file);
        std::fs::read(&path).map_err(|e| {
            format!(
                "{}: cannot read: {e} (an SROS2 enclave holds {})",
                path.display(),
                ENCLAVE_FILES.join(", ")
            )
        })
    };
    let bad = |file: &str, what: String| format!("{}: {what}", dir.join(file).display());
    // Read every file first, so that a missing one is named before a bad one.
    let contents: Vec<Vec<u8>> = ENCLAVE_FILES
        .iter()
        .map(|f| read(f))
        .collect::<Result<_, _>>()?;
    let file = |name: &str| &contents[ENCLAVE_FILES.iter().position(|f| *f == name).unwrap()];
    let certificate = |name: &str| {
        X509::from_pem(file(name)).map_err(|e| {
            bad(
                name,
                format!("not a PEM certificate (truncated or corrupt?): {e}"),
            )
        })
    };

    let identity_ca = certificate(IDENTITY_CA)?;
    let cert = certificate(CERT)?;
    let ca_key = identity_ca
        .public_key()
        .map_err(|e| bad(IDENTITY_CA, format!("no usable public key: {e}")))?;
    if !cert.verify(&ca_key).unwrap_or(false) {
        return Err(bad(
            CERT,
            format!(
                "not signed by {IDENTITY_CA} ({}): a certificate of another CA?",
                name_text(identity_ca.subject_name())
            ),
        ));
    }
    let now = Asn1Time::days_from_now(0).map_err(|e| format!("the clock: {e}"))?;
    if cert.not_after() < now {
        return Err(bad(CERT, format!("expired on {}", cert.not_after())));
    }
    if cert.not_before() > now {
        return Err(bad(CERT, format!("not valid before {}", cert.not_before())));
    }
    let key = PKey::private_key_from_pem(file(KEY)).map_err(|e| {
        bad(
            KEY,
            format!("not an unencrypted PEM private key (truncated or corrupt?): {e}"),
        )
    })?;
    let cert_key = cert
        .public_key()
        .map_err(|e| bad(CERT, format!("no usable public key: {e}")))?;
    if !cert_key.public_eq(&key) {
        return Err(bad(KEY, format!("not the private key of {CERT}")));
    }

    let permissions_ca = certificate(PERMISSIONS_CA)?;
    let _governance = signed_text(file(GOVERNANCE), &permissions_ca)
        .map_err(|e| bad(GOVERNANCE, format!("{e} (against {PERMISSIONS_CA})")))?;
    let permissions = signed_text(file(PERMISSIONS), &permissions_ca)
        .map_err(|e| bad(PERMISSIONS, format!("{e} (against {PERMISSIONS_CA})")))?;

    let subject: Vec<(String, String)> = name_pairs(cert.subject_name());
    let subject_text = name_text(cert.subject_name());
    let grants = grants(&permissions);
    let now_unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let mine: Vec<&Grant> = grants
        .iter()
        .filter(|g| dn_pairs(&g.subject).as_ref() == Some(&subject))
        .collect();
    if mine.is_empty() {
        let others: Vec<&str> = grants.iter().map(|g| g.subject.as_str()).collect();
        return Err(bad(
            PERMISSIONS,
            format!(
                "no grant for the subject of {CERT} ({subject_text}); it grants only: {}",
                if others.is_empty() {
                    "nothing".to_string()
                } else {
                    others.join("; ")
                }
            ),
        ));
    }
    if !mine.iter().any(|g| match (g.not_before, g.not_after) {
        (Some(b), Some(a)) => b <= now_unix && now_unix <= a,
        _ => false,
    }) {
        return Err(bad(
            PERMISSIONS,
            format!("the grant for {subject_text} is not valid now (its <validity>)"),
        ));
    }
    Ok(subject_text)
}

#[cfg(not(feature = "security"))]
pub fn validate(_dir: &Path) -> Result<String, String> {
    Err("this build has no DDS-Security (built without the `security` feature)".into())
}

/// The text an S/MIME document (SROS2's `.p7s`) signs, verified against `ca`.
#[cfg(feature = "security")]
fn signed_text(smime: &[u8], ca: &openssl::x509::X509) -> Result<String, String> {
    use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
    use openssl::stack::Stack;
    use openssl::x509::store::X509StoreBuilder;

    let (pkcs7, content) = Pkcs7::from_smime(smime)
        .map_err(|e| format!("not an S/MIME signed document (truncated or corrupt?): {e}"))?;
    let mut store = X509StoreBuilder::new().map_err(|e| e.to_string())?;
    store.add_cert(ca.clone()).map_err(|e| e.to_string())?;
    let store = store.build();
    let certs = Stack::new().map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    pkcs7
        .verify(
            &certs,
            &store,
            content.as_deref(),
            Some(&mut out),
            Pkcs7Flags::TEXT,
        )
        .map_err(|e| format!("the signature does not verify: {e}"))?;
    String::from_utf8(out).map_err(|_| "the signed text is not UTF-8".to_string())
}

#[cfg(feature = "security")]
fn name_pairs(name: &openssl::x509::X509NameRef) -> Vec<(String, String)> {
    let mut pairs: Vec<(String, String)> = name
        .entries()
        .map(|e| {
            (
                e.object()
                    .nid()
                    .short_name()
                    .unwrap_or("?")
                    .to_ascii_uppercase(),
                e.data().to_string().unwrap_or_default(),
            )
        })
        .collect();
    pairs.sort();
    pairs
}

#[cfg(feature = "security")]
fn name_text(name: &openssl::x509::X509NameRef) -> String {
    name.entries()
        .map(|e| {
            format!(
                "{}={}",
                e.object().nid().short_name().unwrap_or("?"),
                e.data().to_string().unwrap_or_default()
            )
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// A distinguished name of a permissions document (`CN=/x,O=y`) as sorted
/// (attribute, value) pairs; `None` when it does not parse. Escaped commas are not
/// handled (SROS2's names have none).
fn dn_pairs(text: &str) -> Option<Vec<(String, String)>> {
    let mut pairs = Vec::new();
    for part in text.split(',') {
        let (attribute, value) = part.split_once('=')?;
        pairs.push((
            attribute.trim().to_ascii_uppercase(),
            value.trim().to_string(),
        ));
    }
    pairs.sort();
    Some(pairs)
}

/// A grant of a permissions document: its subject and validity (Unix seconds).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grant {
    pub subject: String,
    pub not_before: Option<i64>,
    pub not_after: Option<i64>,
}

/// The grants of a permissions document (a plain scan of its `<grant>` elements, enough
/// for the documents SROS2 and scripts/sros2-keystore.sh write).
pub fn grants(xml: &str) -> Vec<Grant> {
    let element = |text: &str, tag: &str| -> Option<String> {
        let start = text.find(&format!("<{tag}>"))? + tag.len() + 2;
        let end = start + text[start..].find(&format!("</{tag}>"))?;
        Some(text[start..end].trim().to_string())
    };
    xml.split("<grant")
        .skip(1)
        .filter_map(|g| g.split("</grant>").next())
        .map(|g| Grant {
            subject: element(g, "subject_name").unwrap_or_default(),
            not_before: element(g, "not_before").and_then(|t| xsd_date_time(&t)),
            not_after: element(g, "not_after").and_then(|t| xsd_date_time(&t)),
        })
        .collect()
}

/// An XSD dateTime (`2026-01-31T12:00:00`, optionally fractional seconds and `Z` or
/// `+hh:mm`; none means UTC, as RustDDS reads it) as Unix seconds.
pub fn xsd_date_time(text: &str) -> Option<i64> {
    let text = text.trim();
    let (date, time) = text.split_once('T')?;
    let mut d = date.split('-').map(|p| p.parse::<i64>());
    let (y, m, day) = (d.next()?.ok()?, d.next()?.ok()?, d.next()?.ok()?);
    let (clock, offset) = match time.find(['Z', '+', '-']) {
        Some(i) => (&time[..i], &time[i..]),
        None => (time, ""),
    };
    let mut c = clock.split(':');
    let h: i64 = c.next()?.parse().ok()?;
    let min: i64 = c.next()?.parse().ok()?;
    let s: f64 = c.next()?.parse().ok()?;
    let offset_s = match offset {
        "" | "Z" => 0,
        o => {
            let sign = if o.starts_with('-') { -1 } else { 1 };
            let (oh, om) = o[1..].split_once(':')?;
            sign * (oh.parse::<i64>().ok()? * 3600 + om.parse::<i64>().ok()? * 60)
        }
    };
    if !(1..=12).contains(&m) || !(1..=31).contains(&day) || h > 24 || min > 59 {
        return None;
    }
    // Days from the civil date (Howard Hinnant's days_from_civil).
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146097 + doe - 719468;
    Some(days * 86400 + h * 3600 + min * 60 + s as i64 - offset_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(vars: &[(&str, &str)]) -> SecurityEnv {
        let map: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        SecurityEnv::from_lookup(|k| map.get(k).cloned())
    }

    #[test]
    fn variables_as_rcl_reads_them() {
        assert_eq!(env(&[]), SecurityEnv::default());
        assert_eq!(resolve(&env(&[]), Some("/x")), Ok(Security::Off));
        // Only "true" enables, only "Enforce" enforces.
        assert!(!env(&[("ROS_SECURITY_ENABLE", "1")]).enable);
        assert!(!env(&[("ROS_SECURITY_ENABLE", "TRUE")]).enable);
        let e = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "enforce"),
        ]);
        assert!(e.enable);
        assert_eq!(e.strategy, Strategy::Permissive);
        let e = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", ""),
        ]);
        assert_eq!(e.strategy, Strategy::Enforce);
        assert_eq!(e.keystore, None);
        let err = resolve(&e, Some("/centroidal_planner")).unwrap_err();
        assert!(err.contains("ROS_SECURITY_KEYSTORE"), "{err}");
    }

    #[test]
    fn enclave_names_resolve_in_the_keystore() {
        let dir = std::env::temp_dir().join(format!("sros2-names-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("enclaves/a/b")).unwrap();
        assert_eq!(enclave_dir(&dir, "/a/b"), dir.join("enclaves/a/b"));
        let base = [
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", dir.to_str().unwrap()),
        ];
        let e = env(&base);
        for (arg, needle) in [
            (Some("relative"), "absolute"),
            (Some("/../x"), "'..'"),
            (Some("/nowhere"), "no directory"),
            (None, "the default enclave"),
        ] {
            let err = resolve(&e, arg).unwrap_err();
            assert!(err.contains(needle) || !SUPPORTED, "{arg:?}: {err}");
        }
        // The override wins over --enclave.
        let mut vars = base.to_vec();
        vars.push(("ROS_SECURITY_ENCLAVE_OVERRIDE", "/over"));
        let err = resolve(&env(&vars), Some("/a/b")).unwrap_err();
        assert!(
            err.contains("/over") && err.contains("ROS_SECURITY_ENCLAVE_OVERRIDE") || !SUPPORTED,
            "{err}"
        );
        // Permissive: a plain participant, with the reason.
        vars[1] = ("ROS_SECURITY_STRATEGY", "Permissive");
        match resolve(&env(&vars), None).unwrap() {
            Security::Unsecured { reason } => assert!(reason.contains("/over"), "{reason}"),
            other => panic!("{other:?}"),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn permissions_grants_and_dates() {
        assert_eq!(xsd_date_time("1970-01-01T00:00:00"), Some(0));
        assert_eq!(xsd_date_time("2000-03-01T00:00:00Z"), Some(951868800));
        assert_eq!(
            xsd_date_time("2018-10-26T22:45:30+02:00"),
            xsd_date_time("2018-10-26T20:45:30")
        );
        assert_eq!(xsd_date_time("2018-13-26T22:45:30"), None);
        let xml = "<permissions><grant name=\"a\"><subject_name>CN=/a</subject_name><validity><not_before>2020-01-01T00:00:00</not_before><not_after>2030-01-01T00:00:00</not_after></validity></grant><grant name=\"b\"><subject_name>CN=/b, O=x</subject_name></grant></permissions>";
        let g = grants(xml);
        assert_eq!(g.len(), 2);
        assert_eq!(g[0].subject, "CN=/a");
        assert_eq!(g[0].not_before, xsd_date_time("2020-01-01T00:00:00"));
        assert_eq!(g[1].not_after, None);
        assert_eq!(
            dn_pairs(&g[1].subject),
            Some(vec![("CN".into(), "/b".into()), ("O".into(), "x".into())])
        );
    }

    /// A keystore made by scripts/sros2-keystore.sh (openssl), enclaves checked, then
    /// broken one file at a time.
    #[cfg(feature = "security")]
    #[test]
    fn enclave_files_are_validated_and_bad_ones_named() {
        use std::process::Command;
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/sros2-keystore.sh");
        let root = std::env::temp_dir().join(format!("sros2-validate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let make = |args: &[&str]| {
            let out = Command::new(&script).args(args).output().unwrap();
            assert!(
                out.status.success(),
                "{args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        };
        let ks = root.join("ks");
        let other = root.join("other");
        make(&[ks.to_str().unwrap()]);
        make(&[other.to_str().unwrap()]);
        make(&[
            "--expired",
            "enclave",
            ks.to_str().unwrap(),
            "/expired",
            "robot",
        ]);
        let planner = enclave_dir(&ks, "/centroidal_planner");
        assert_eq!(validate(&planner), Ok("CN=/centroidal_planner".into()));
        assert_eq!(
            validate(&enclave_dir(&ks, "/robot_stack")),
            Ok("CN=/robot_stack".into())
        );
        let expired = validate(&enclave_dir(&ks, "/expired")).unwrap_err();
        assert!(expired.contains("cert.pem: expired"), "{expired}");

        // Each case: a copy of the planner's enclave with one file changed.
        let case = |name: &str, file: &str, contents: Vec<u8>| -> String {
            let dir = root.join(name);
            std::fs::create_dir_all(&dir).unwrap();
            for f in ENCLAVE_FILES {
                std::fs::copy(planner.join(f), dir.join(f)).unwrap();
            }
            if contents.is_empty() {
                std::fs::remove_file(dir.join(file)).unwrap();
            } else {
                std::fs::write(dir.join(file), contents).unwrap();
            }
            validate(&dir).unwrap_err()
        };
        let read = |dir: &Path, f: &str| std::fs::read(dir.join(f)).unwrap();
        let half = |dir: &Path, f: &str| {
            let b = read(dir, f);
            b[..b.len() / 2].to_vec()
        };
        let err = case("missing", KEY, Vec::new());
        assert!(err.contains("key.pem: cannot read"), "{err}");
        let err = case("truncated_cert", CERT, half(&planner, CERT));
        assert!(err.contains("cert.pem: not a PEM certificate"), "{err}");
        let err = case("truncated_ca", IDENTITY_CA, half(&planner, IDENTITY_CA));
        assert!(err.contains("identity_ca.cert.pem: not a PEM"), "{err}");
        let err = case("truncated_key", KEY, half(&planner, KEY));
        assert!(err.contains("key.pem: not an unencrypted PEM"), "{err}");
        let other_planner = enclave_dir(&other, "/centroidal_planner");
        let err = case("other_ca_cert", CERT, read(&other_planner, CERT));
        assert!(err.contains("cert.pem: not signed by identity_ca"), "{err}");
        let err = case("other_key", KEY, read(&other_planner, KEY));
        assert!(err.contains("key.pem: not the private key"), "{err}");
        let err = case("other_ca_gov", GOVERNANCE, read(&other_planner, GOVERNANCE));
        assert!(
            err.contains("governance.p7s: the signature does not verify"),
            "{err}"
        );
        // The signed text changed after signing: a wrong signature.
        let tampered = String::from_utf8(read(&planner, PERMISSIONS))
            .unwrap()
            .replacen("rt/centroidal/trajectory", "rt/centroidal/trajectorx", 1)
            .into_bytes();
        let err = case("tampered", PERMISSIONS, tampered);
        assert!(
            err.contains("permissions.p7s: the signature does not verify"),
            "{err}"
        );
        let err = case("truncated_perm", PERMISSIONS, half(&planner, PERMISSIONS));
        assert!(err.contains("permissions.p7s: "), "{err}");
        // Permissions of another subject (properly signed).
        let robot = enclave_dir(&ks, "/robot_stack");
        let err = case("other_subject", PERMISSIONS, read(&robot, PERMISSIONS));
        assert!(
            err.contains("permissions.p7s: no grant for the subject of cert.pem (CN=/centroidal_planner); it grants only: CN=/robot_stack"),
            "{err}"
        );
        // Through resolve: Enforce names the file, Permissive falls back.
        std::fs::create_dir_all(ks.join("enclaves/broken")).unwrap();
        for f in ENCLAVE_FILES {
            std::fs::copy(planner.join(f), ks.join("enclaves/broken").join(f)).unwrap();
        }
        std::fs::write(
            ks.join("enclaves/broken/cert.pem"),
            b"-----BEGIN CERTIFICATE-----\nMIIB",
        )
        .unwrap();
        let vars = [
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", ks.to_str().unwrap()),
        ];
        let err = resolve(&env(&vars), Some("/broken")).unwrap_err();
        assert!(
            err.contains("broken/cert.pem: not a PEM certificate"),
            "{err}"
        );
        match resolve(&env(&vars), Some("/centroidal_planner")).unwrap() {
            Security::Secure(e) => {
                assert_eq!(e.dir, planner);
                assert_eq!(e.subject, "CN=/centroidal_planner");
            }
            other => panic!("{other:?}"),
        }
        let permissive = [vars[0], ("ROS_SECURITY_STRATEGY", "Permissive"), vars[2]];
        assert!(matches!(
            resolve(&env(&permissive), Some("/broken")).unwrap(),
            Security::Unsecured { .. }
        ));
        let _ = std::fs::remove_dir_all(&root);
    }
}
