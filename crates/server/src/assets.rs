//! The browser UI, embedded at compile time from `web/`.
//!
//! `web/dist/app.js` is built from the TypeScript in `web/src` by
//! `npm run build` (in `web/`) and committed, so building the server needs
//! no Node; CI rebuilds it and fails if the committed bundle is stale.

pub const INDEX_HTML: &str = include_str!("../../../web/index.html");
pub const STYLE_CSS: &str = include_str!("../../../web/style.css");
pub const APP_JS: &str = include_str!("../../../web/dist/app.js");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_refers_to_the_embedded_files_only() {
        assert!(INDEX_HTML.contains("src=\"/app.js\""));
        assert!(INDEX_HTML.contains("href=\"/style.css\""));
        assert!(!APP_JS.is_empty() && !STYLE_CSS.is_empty());
        // No third-party host: everything comes from this server.
        assert!(!INDEX_HTML.contains("://"));
    }
}
