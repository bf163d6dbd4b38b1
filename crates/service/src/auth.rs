//! Access control: API keys with two scopes, `read` and `write`, from the environment.
//!
//! Keys come from `RAILWIM_API_KEYS` (comma-separated `scope:key` or `scope:sha256:HEX`) and/or the
//! file named by `RAILWIM_API_KEYS_FILE` (one `scope key` or `scope sha256:HEX` per line, `#`
//! comments). Only SHA-256 hashes are kept in memory, and nothing is stored in the database. A
//! request presents its key as `Authorization: Bearer KEY` or `X-API-Key: KEY`; its hash is
//! compared with every configured hash in constant time.
//!
//! `GET`/`HEAD`/`OPTIONS` need `read` (or `write`); anything else needs `write`. `/health`,
//! `/openapi.json` and `/docs` are open. With no key configured every request passes, and
//! [`super::run`] refuses to listen on anything but loopback.

use axum::extract::{Request, State};
use axum::http::{HeaderMap, Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use super::error::ApiError;

/// What a key allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// GET (and HEAD, OPTIONS).
    Read,
    /// Everything, reads included.
    Write,
}

impl Scope {
    fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "read" => Some(Self::Read),
            "write" => Some(Self::Write),
            _ => None,
        }
    }

    fn allows(self, needed: Scope) -> bool {
        self == Scope::Write || needed == Scope::Read
    }
}

/// The shortest key accepted in clear: shorter keys can be guessed.
pub const MIN_KEY_LEN: usize = 16;

/// The configured keys, as hashes.
#[derive(Debug, Clone, Default)]
pub struct Auth {
    keys: Vec<(Scope, [u8; 32])>,
}

fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

/// Equality of two hashes that takes the same time wherever they differ.
fn ct_eq(a: &[u8; 32], b: &[u8; 32]) -> bool {
    a[..].ct_eq(&b[..]).into()
}

fn parse_hex32(s: &str) -> Option<[u8; 32]> {
    let s = s.trim();
    if s.len() != 64 || !s.is_ascii() {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

impl Auth {
    /// No keys: every request passes (loopback only, see [`super::run`]).
    pub fn none() -> Self {
        Self::default()
    }

    pub fn is_enabled(&self) -> bool {
        !self.keys.is_empty()
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// One key given as `scope` and `value` (a key in clear, or `sha256:HEX`).
    pub fn add(&mut self, scope: &str, value: &str, origin: &str) -> Result<(), String> {
        let scope = Scope::parse(scope).ok_or_else(|| {
            format!(
                "{origin}: scope must be read or write (got {:?})",
                scope.trim()
            )
        })?;
        let value = value.trim();
        let hash = match value.strip_prefix("sha256:") {
            Some(hex) => parse_hex32(hex)
                .ok_or_else(|| format!("{origin}: sha256: must be followed by 64 hex digits"))?,
            None if value.len() >= MIN_KEY_LEN && !value.chars().any(char::is_whitespace) => {
                sha256(value.as_bytes())
            }
            None => {
                return Err(format!(
                    "{origin}: a key must be at least {MIN_KEY_LEN} characters without spaces (or sha256:HEX)"
                ));
            }
        };
        self.keys.push((scope, hash));
        Ok(())
    }

    /// `scope:key,scope:sha256:HEX,…` (the form of `RAILWIM_API_KEYS`).
    pub fn add_list(&mut self, list: &str, origin: &str) -> Result<(), String> {
        for (i, entry) in list.split(',').map(str::trim).enumerate() {
            if entry.is_empty() {
                continue;
            }
            let (scope, value) = entry
                .split_once(':')
                .ok_or_else(|| format!("{origin}: entry {} must be scope:key", i + 1))?;
            self.add(scope, value, &format!("{origin} entry {}", i + 1))?;
        }
        Ok(())
    }

    /// Lines of `scope key` or `scope sha256:HEX` (the form of `RAILWIM_API_KEYS_FILE`).
    pub fn add_file_text(&mut self, text: &str, origin: &str) -> Result<(), String> {
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let (scope, value) = line
                .split_once(char::is_whitespace)
                .ok_or_else(|| format!("{origin} line {}: must be `scope key`", i + 1))?;
            self.add(scope, value, &format!("{origin} line {}", i + 1))?;
        }
        Ok(())
    }

    /// `RAILWIM_API_KEYS` and `RAILWIM_API_KEYS_FILE`; an error names the variable and entry.
    pub fn from_env() -> Result<Self, String> {
        let mut auth = Self::none();
        if let Ok(list) = std::env::var("RAILWIM_API_KEYS") {
            auth.add_list(&list, "RAILWIM_API_KEYS")?;
        }
        if let Ok(path) = std::env::var("RAILWIM_API_KEYS_FILE")
            && !path.trim().is_empty()
        {
            let text = std::fs::read_to_string(path.trim())
                .map_err(|e| format!("RAILWIM_API_KEYS_FILE {}: {e}", path.trim()))?;
            auth.add_file_text(&text, &format!("RAILWIM_API_KEYS_FILE {}", path.trim()))?;
        }
        Ok(auth)
    }

    /// The best scope of a presented key, `None` if it matches no configured key. Every
    /// configured hash is compared, in constant time, whatever matches first.
    pub fn scope_of(&self, key: &str) -> Option<Scope> {
        let h = sha256(key.as_bytes());
        let mut best = None;
        for (scope, k) in &self.keys {
            if ct_eq(&h, k) && best != Some(Scope::Write) {
                best = Some(*scope);
            }
        }
        best
    }
}

/// Routes anyone may call: liveness and the API's own description.
fn is_open(path: &str) -> bool {
    path == "/health" || path == "/openapi.json" || path == "/docs" || path.starts_with("/docs/")
}

/// The key a request presents: `Authorization: Bearer KEY`, else `X-API-Key: KEY`.
fn presented_key(headers: &HeaderMap) -> Result<Option<String>, ApiError> {
    if let Some(v) = headers.get(header::AUTHORIZATION) {
        let v = v
            .to_str()
            .map_err(|_| ApiError::unauthorized("the Authorization header is not text"))?;
        let (scheme, token) = v.trim().split_once(' ').unwrap_or((v.trim(), ""));
        if !scheme.eq_ignore_ascii_case("bearer") || token.trim().is_empty() {
            return Err(ApiError::unauthorized(
                "the Authorization header must be `Bearer <API key>`",
            ));
        }
        return Ok(Some(token.trim().to_string()));
    }
    if let Some(v) = headers.get("x-api-key") {
        let v = v
            .to_str()
            .map_err(|_| ApiError::unauthorized("the X-API-Key header is not text"))?;
        return Ok(Some(v.trim().to_string()));
    }
    Ok(None)
}

/// The scope a request needs: reads need `read`, anything else `write`.
pub fn needed_scope(method: &Method) -> Scope {
    if method == Method::GET || method == Method::HEAD || method == Method::OPTIONS {
        Scope::Read
    } else {
        Scope::Write
    }
}

/// Middleware: 401 without a known key, 403 with a key lacking the scope.
pub async fn require_key(
    State(auth): State<std::sync::Arc<Auth>>,
    req: Request,
    next: Next,
) -> Response {
    if !auth.is_enabled() || is_open(req.uri().path()) {
        return next.run(req).await;
    }
    let key = match presented_key(req.headers()) {
        Ok(Some(k)) => k,
        Ok(None) => {
            return ApiError::unauthorized(
                "an API key is required: send `Authorization: Bearer <key>` or `X-API-Key: <key>`",
            )
            .into_response();
        }
        Err(e) => return e.into_response(),
    };
    let needed = needed_scope(req.method());
    match auth.scope_of(&key) {
        None => ApiError::unauthorized("the API key is not valid").into_response(),
        Some(scope) if !scope.allows(needed) => ApiError::forbidden(format!(
            "this API key has the read scope; {} needs write",
            req.method()
        ))
        .into_response(),
        Some(_) => next.run(req).await,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_from_list_and_file() {
        let mut a = Auth::none();
        a.add_list(
            "read:reader-key-0123456789, write:writer-key-0123456789",
            "env",
        )
        .unwrap();
        let hex = super::super::ids::sha256_hex(b"hashed-key-0123456789");
        a.add_file_text(&format!("# comment\n\nwrite sha256:{hex}\n"), "file")
            .unwrap();
        assert_eq!(a.len(), 3);
        assert_eq!(a.scope_of("reader-key-0123456789"), Some(Scope::Read));
        assert_eq!(a.scope_of("writer-key-0123456789"), Some(Scope::Write));
        assert_eq!(a.scope_of("hashed-key-0123456789"), Some(Scope::Write));
        assert_eq!(a.scope_of("nope"), None);
        assert!(
            Auth::none()
                .add_list("admin:x0123456789abcdefg", "e")
                .is_err()
        );
        assert!(Auth::none().add_list("read:short", "e").is_err());
        assert!(Auth::none().add_list("read:sha256:abc", "e").is_err());
        assert!(Auth::none().add_file_text("write", "f").is_err());
    }

    #[test]
    fn scopes() {
        assert!(Scope::Write.allows(Scope::Read));
        assert!(Scope::Write.allows(Scope::Write));
        assert!(Scope::Read.allows(Scope::Read));
        assert!(!Scope::Read.allows(Scope::Write));
        assert_eq!(needed_scope(&Method::DELETE), Scope::Write);
        assert_eq!(needed_scope(&Method::GET), Scope::Read);
    }
}
