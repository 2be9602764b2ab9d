//! The fmuResourceLocation URI of fmi2Instantiate → a directory path.
//!
//! FMI 2.0 passes the resources folder as a URI (RFC 3986 / RFC 8089 `file` scheme). Hosts
//! write it in several legal forms, all accepted here:
//! `file:///abs/path`, `file:/abs/path`, `file://localhost/abs/path`, with or without a
//! trailing slash, percent-encoded octets (`%20` for a space, UTF-8 sequences), and (as
//! some hosts do) unencoded spaces. Another host name (`file://server/share`) and other
//! schemes are refused; so are malformed escapes and escapes decoding to invalid UTF-8 or
//! to NUL.

use std::path::PathBuf;

use super::CosimError;

fn hex(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

/// Decodes `%XX` escapes of `s` (UTF-8 checked); the error says what is wrong.
pub fn percent_decode(s: &str) -> Result<String, String> {
    let bad = |reason: String| reason;
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let (h, l) = match (
                b.get(i + 1).and_then(|&c| hex(c)),
                b.get(i + 2).and_then(|&c| hex(c)),
            ) {
                (Some(h), Some(l)) => (h, l),
                _ => return Err(bad(format!("malformed percent escape at byte {i}"))),
            };
            let v = h * 16 + l;
            if v == 0 {
                return Err(bad("percent escape %00 (NUL) in a path".into()));
            }
            out.push(v);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| bad("percent escapes do not decode to UTF-8".into()))
}

/// The local directory named by the resource-location URI `uri` (see the module doc);
/// the trailing slash is removed (except for the root).
pub fn resource_dir(uri: &str) -> Result<PathBuf, CosimError> {
    let bad = |reason: &str| CosimError::Resource {
        path: uri.to_string(),
        reason: reason.to_string(),
    };
    let rest = if uri.len() >= 5 && uri[..5].eq_ignore_ascii_case("file:") {
        &uri[5..]
    } else {
        return Err(bad("not a file: URI (expected file:///path)"));
    };
    let path = if let Some(after) = rest.strip_prefix("//") {
        // Authority: empty or localhost.
        let end = after.find('/').unwrap_or(after.len());
        let host = &after[..end];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(bad(
                "file URI with a remote host (only an empty host or localhost)",
            ));
        }
        &after[end..]
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(bad("file URI without an absolute path"));
    }
    let mut decoded = percent_decode(path).map_err(|r| bad(&r))?;
    while decoded.len() > 1 && decoded.ends_with('/') {
        decoded.pop();
    }
    Ok(PathBuf::from(decoded))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_legal_form_gives_the_same_directory() {
        let want = PathBuf::from("/srv/my fmu/resources");
        for uri in [
            "file:///srv/my%20fmu/resources",
            "file:///srv/my%20fmu/resources/",
            "file:/srv/my%20fmu/resources",
            "file:/srv/my fmu/resources/",
            "file://localhost/srv/my%20fmu/resources",
            "FILE://LocalHost/srv/my%20fmu/resources//",
            "file:///srv/my%20fm%75/resources",
        ] {
            assert_eq!(resource_dir(uri).unwrap(), want, "{uri}");
        }
        assert_eq!(resource_dir("file:///").unwrap(), PathBuf::from("/"));
        assert_eq!(
            resource_dir("file:///t/%C3%A9t%C3%A9").unwrap(),
            PathBuf::from("/t/été")
        );
    }

    #[test]
    fn bad_forms_are_refused_with_the_uri() {
        for uri in [
            "http://x/y",
            "file://server/share",
            "file:relative/path",
            "file:///a%2",
            "file:///a%zz",
            "file:///a%00b",
            "file:///a%ff",
            "/plain/path",
        ] {
            let e = resource_dir(uri).unwrap_err().to_string();
            assert!(e.contains(uri), "{uri}: {e}");
        }
    }
}
