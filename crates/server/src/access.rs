//! Who may talk to the viewer: host names, origins and the access token.
//!
//! Not a part of the paper: the viewer serves a patient's volume, so it
//! answers only requests that are plainly meant for it.
//! - On loopback, only loopback host names (against DNS rebinding).
//! - Everywhere, one `Host` header, a request target that names no other
//!   host, and same-origin WebSocket and API requests (another site open in
//!   the same browser must not read the volume).
//! - With a token (the default off loopback, as Jupyter does), every request
//!   carries it: `?token=` on the first visit, which sets an HttpOnly,
//!   SameSite=Strict cookie that the page's own requests and WebSocket then
//!   send. Tokens are compared in constant time and never logged.

use std::fmt;
use std::net::{IpAddr, SocketAddr};

use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::response::{IntoResponse, Response};

/// A secret that every request must carry.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

/// Why a token was refused.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum TokenError {
    #[error("the token is empty")]
    Empty,
    #[error("the token is {0} bytes long; at most {max} are accepted", max = Token::MAX_LEN)]
    TooLong(usize),
    #[error("the token may only contain letters, digits and '-', '.', '_', '~' (it goes into a URL and a cookie unescaped)")]
    BadCharacter,
    #[error("no random numbers for a token: {0}")]
    Random(String),
}

impl Token {
    pub const MAX_LEN: usize = 256;

    /// A token given by the user (a file, the environment); surrounding
    /// white space is dropped.
    pub fn new(text: &str) -> Result<Token, TokenError> {
        let t = text.trim();
        if t.is_empty() {
            return Err(TokenError::Empty);
        }
        if t.len() > Self::MAX_LEN {
            return Err(TokenError::TooLong(t.len()));
        }
        if !t.bytes().all(|b| b.is_ascii_alphanumeric() || b"-._~".contains(&b)) {
            return Err(TokenError::BadCharacter);
        }
        Ok(Token(t.to_string()))
    }

    /// 24 random bytes from the OS, as 48 hex digits (Jupyter's length).
    pub fn generate() -> Result<Token, TokenError> {
        let mut bytes = [0u8; 24];
        getrandom::fill(&mut bytes).map_err(|e| TokenError::Random(e.to_string()))?;
        Ok(Token(bytes.iter().map(|b| format!("{b:02x}")).collect()))
    }

    /// The secret itself, for the one URL that is printed.
    pub fn reveal(&self) -> &str {
        &self.0
    }

    /// Constant time in the contents: a timing attack learns only the length.
    fn matches(&self, given: &[u8]) -> bool {
        let own = self.0.as_bytes();
        let diff = own.iter().zip(given).fold(0u8, |acc, (a, b)| acc | (a ^ b));
        own.len() == given.len() && std::hint::black_box(diff) == 0
    }
}

/// Never printed by `{:?}` (an options struct in a log must not leak it).
impl fmt::Debug for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Token(<redacted>)")
    }
}

/// Whether requests need a token.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Access {
    /// Anyone who reaches the port (loopback, or `--no-token`).
    #[default]
    Open,
    Token(Token),
}

/// What a request was found to be.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Verdict {
    Pass,
    /// It carried the token in its query: set the cookie (and send a page
    /// visit on to the same path without the token in the address bar).
    PassSetCookie,
    Refuse(StatusCode, &'static str),
}

/// Checks every request before it reaches a route.
pub(crate) struct Guard {
    /// Bound to loopback: only loopback host names (any port, so that an
    /// SSH tunnel may forward from another local port).
    loopback_only: bool,
    access: Access,
    /// `brickcast-token-PORT`: two viewers on one host keep their own cookie.
    cookie: String,
}

impl Guard {
    pub(crate) fn new(local: SocketAddr, access: Access) -> Guard {
        Guard {
            loopback_only: local.ip().is_loopback(),
            access,
            cookie: format!("brickcast-token-{}", local.port()),
        }
    }

    pub(crate) fn check(&self, uri: &Uri, headers: &HeaderMap) -> Verdict {
        if let Err(why) = self.check_host(uri, headers) {
            return Verdict::Refuse(StatusCode::BAD_REQUEST, why);
        }
        if self.loopback_only
            && !headers
                .get(header::HOST)
                .and_then(|h| h.to_str().ok())
                .is_some_and(is_loopback_name)
        {
            return Verdict::Refuse(StatusCode::FORBIDDEN, "this viewer only answers to loopback host names");
        }
        if let Err(why) = self.check_origin(headers) {
            return Verdict::Refuse(StatusCode::FORBIDDEN, why);
        }
        let Access::Token(token) = &self.access else {
            return Verdict::Pass;
        };
        if query_token(uri).is_some_and(|t| token.matches(t)) {
            return Verdict::PassSetCookie;
        }
        if self.cookie_tokens(headers).any(|t| token.matches(t)) {
            return Verdict::Pass;
        }
        Verdict::Refuse(
            StatusCode::FORBIDDEN,
            "this viewer needs its token: open the URL with ?token=... that `brickcast view` printed",
        )
    }

    /// One `Host`, and a request target (absolute form) naming the same one:
    /// anything else is malformed, or aimed at a proxy.
    fn check_host(&self, uri: &Uri, headers: &HeaderMap) -> Result<(), &'static str> {
        let mut hosts = headers.get_all(header::HOST).iter();
        let host = hosts.next().and_then(|h| h.to_str().ok()).ok_or("missing Host header")?;
        if hosts.next().is_some() {
            return Err("more than one Host header");
        }
        // RFC 9112 §3.2.2: the target's authority overrides Host, so a proxy
        // or cache that reads the other one must not be fooled.
        if uri.authority().is_some_and(|a| !a.as_str().eq_ignore_ascii_case(host)) {
            return Err("the request target names another host than the Host header");
        }
        Ok(())
    }

    /// Browsers send Origin on WebSocket and cross-origin requests: it must
    /// be this server itself.
    fn check_origin(&self, headers: &HeaderMap) -> Result<(), &'static str> {
        let Some(origin) = headers.get(header::ORIGIN) else {
            return Ok(());
        };
        let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or_default();
        let same = origin
            .to_str()
            .ok()
            .and_then(|o| o.strip_prefix("http://"))
            .is_some_and(|o| o.eq_ignore_ascii_case(host));
        if same {
            Ok(())
        } else {
            Err("cross-origin requests are refused")
        }
    }

    fn cookie_tokens<'a>(&'a self, headers: &'a HeaderMap) -> impl Iterator<Item = &'a [u8]> + 'a {
        headers
            .get_all(header::COOKIE)
            .iter()
            .flat_map(|h| h.as_bytes().split(|&b| b == b';'))
            .filter_map(move |pair| {
                let pair = pair.trim_ascii();
                let rest = pair.strip_prefix(self.cookie.as_bytes())?;
                rest.strip_prefix(b"=")
            })
    }

    /// The response to a request that carried the token in its query: a
    /// page visit is sent to the same path without it (so that it leaves the
    /// address bar), anything else is answered as is; both set the cookie.
    pub(crate) fn with_cookie(&self, method: &Method, uri: &Uri, res: impl FnOnce() -> Response) -> Response {
        let Access::Token(token) = &self.access else {
            return res();
        };
        let mut res = if method == Method::GET && uri.path() == "/" {
            (StatusCode::SEE_OTHER, [(header::LOCATION, "/")]).into_response()
        } else {
            res()
        };
        let cookie = format!("{}={}; Path=/; HttpOnly; SameSite=Strict", self.cookie, token.reveal());
        if let Ok(v) = HeaderValue::from_str(&cookie) {
            res.headers_mut().append(header::SET_COOKIE, v);
        }
        res
    }
}

/// The value of `token=` in the query, if any (tokens need no unescaping).
fn query_token(uri: &Uri) -> Option<&[u8]> {
    uri.query()?.split('&').find_map(|kv| kv.strip_prefix("token=")).map(str::as_bytes)
}

/// `localhost`, `127.x.y.z` or `[::1]`, with or without a port.
fn is_loopback_name(host: &str) -> bool {
    let name = match host.rsplit_once(':') {
        // "[::1]:8432", "127.0.0.1:8432", "localhost:8432"; a bare "::1" has no brackets.
        Some((name, port)) if port.bytes().all(|b| b.is_ascii_digit()) && !name.ends_with(':') => name,
        _ => host,
    };
    let name = name.trim_start_matches('[').trim_end_matches(']');
    name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&'static str, &'static str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.append(*k, HeaderValue::from_static(v));
        }
        h
    }

    fn ok(g: &Guard, pairs: &[(&'static str, &'static str)]) -> bool {
        g.check(&Uri::from_static("/"), &headers(pairs)) == Verdict::Pass
    }

    #[test]
    fn loopback_guard_refuses_other_hosts_and_origins() {
        let g = Guard::new("127.0.0.1:8432".parse().unwrap(), Access::Open);
        assert!(ok(&g, &[("host", "127.0.0.1:8432")]));
        assert!(ok(&g, &[("host", "localhost:8432"), ("origin", "http://localhost:8432")]));
        // A tunnel from another local port.
        assert!(ok(&g, &[("host", "localhost:9000")]));
        assert!(ok(&g, &[("host", "[::1]:8432")]));
        assert!(ok(&g, &[("host", "127.0.0.1")]));
        // DNS rebinding: a foreign name that resolves to us.
        assert!(!ok(&g, &[("host", "evil.example:8432")]));
        assert!(!ok(&g, &[("host", "localhost.evil.example:8432")]));
        assert!(!ok(&g, &[("host", "10.0.0.1:8432")]));
        // Another site's page opening our WebSocket.
        assert!(!ok(&g, &[("host", "127.0.0.1:8432"), ("origin", "http://evil.example")]));
        assert!(!ok(&g, &[]));
        assert!(!ok(&g, &[("host", "127.0.0.1:8432"), ("host", "evil.example")]));
        // Bound elsewhere: any host, but still same-origin only.
        let g = Guard::new("0.0.0.0:8432".parse().unwrap(), Access::Open);
        assert!(ok(&g, &[("host", "scanner.lan:8432")]));
        assert!(!ok(&g, &[("host", "scanner.lan:8432"), ("origin", "http://evil.example")]));
        let foreign = Uri::from_static("http://evil.example/api/info");
        assert!(matches!(
            g.check(&foreign, &headers(&[("host", "scanner.lan:8432")])),
            Verdict::Refuse(StatusCode::BAD_REQUEST, _)
        ));
        let own = Uri::from_static("http://scanner.lan:8432/api/info");
        assert_eq!(g.check(&own, &headers(&[("host", "scanner.lan:8432")])), Verdict::Pass);
    }

    #[test]
    fn the_token_is_taken_from_the_query_or_the_cookie_and_compared_whole() {
        let token = Token::new("s3cret-token").unwrap();
        let g = Guard::new("0.0.0.0:8432".parse().unwrap(), Access::Token(token));
        let host = ("host", "scanner.lan:8432");
        let check = |uri: &'static str, h: &[(&'static str, &'static str)]| g.check(&Uri::from_static(uri), &headers(h));
        assert_eq!(check("/?token=s3cret-token", &[host]), Verdict::PassSetCookie);
        assert_eq!(check("/ws?a=1&token=s3cret-token", &[host]), Verdict::PassSetCookie);
        assert_eq!(
            check("/", &[host, ("cookie", "x=1; brickcast-token-8432=s3cret-token")]),
            Verdict::Pass
        );
        for bad in [
            "/",
            "/?token=",
            "/?token=s3cret-toke",
            "/?token=s3cret-token2",
            "/?xtoken=s3cret-token",
        ] {
            assert!(matches!(check(bad, &[host]), Verdict::Refuse(StatusCode::FORBIDDEN, _)), "{bad}");
        }
        // Another viewer's cookie (another port), or a near miss.
        assert!(matches!(
            check("/", &[host, ("cookie", "brickcast-token-9000=s3cret-token")]),
            Verdict::Refuse(..)
        ));
        assert!(matches!(
            check("/", &[host, ("cookie", "brickcast-token-8432=S3cret-token")]),
            Verdict::Refuse(..)
        ));
        assert_eq!(
            format!("{:?}", Access::Token(Token::new("abc").unwrap())),
            "Token(Token(<redacted>))"
        );
    }

    #[test]
    fn tokens_are_url_safe_and_generated_tokens_differ() {
        assert_eq!(Token::new(" abc_DEF-1.2~ \n").unwrap().reveal(), "abc_DEF-1.2~");
        assert_eq!(Token::new(" \n"), Err(TokenError::Empty));
        assert_eq!(Token::new("a b"), Err(TokenError::BadCharacter));
        assert_eq!(Token::new("a;b"), Err(TokenError::BadCharacter));
        assert_eq!(Token::new(&"a".repeat(300)), Err(TokenError::TooLong(300)));
        let (a, b) = (Token::generate().unwrap(), Token::generate().unwrap());
        assert_eq!(a.reveal().len(), 48);
        assert_ne!(a, b);
    }
}
