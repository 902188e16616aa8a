//! The page: its data ([`Page`]) and the HTML file ([`render`]) that carries the viewer's
//! code and that data together.
//!
//! The data goes into a `<script type="application/json">` element, every `<` written as
//! `\u003c`, so no record or log can end the element early; the viewer reads it with
//! `JSON.parse`.

use serde::Serialize;

use crate::logs::RunCurves;

/// The version of the page's data ([`Page`]), which the viewer's code checks.
pub const PAGE_FORMAT: u32 = 1;

const TEMPLATE: &str = include_str!("../assets/viewer.html");
const CSS: &str = include_str!("../assets/viewer.css");
const JS: &str = include_str!("../assets/viewer.js");

/// One episode on the page: a record as read from its file (the viewer validates it), or
/// why it could not be read.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeEntry {
    /// Which path it came from (a lane of the side-by-side view per source).
    pub source: String,
    /// The record's file, or the run folder and case it was played from.
    pub file: String,
    /// The record's JSON (`herd_sim::EpisodeRecord`), absent when it could not be read.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record: Option<serde_json::Value>,
    /// Why the record could not be read (shown on the page in its place).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The velocity (m/s, at heading 0) of each action of the record's action set, in
    /// action-set order: where the fan of action values is drawn. Empty without a set.
    pub candidates: Vec<[f64; 2]>,
    /// Whether the candidates turn with the robot's heading (unicycle and TurtleBot
    /// actions) rather than being world-frame (holonomic).
    pub turn: bool,
}

/// Everything one page shows.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Page {
    /// [`PAGE_FORMAT`].
    pub format: u32,
    /// Which herd wrote the page.
    pub generator: String,
    /// The page's title.
    pub title: String,
    pub episodes: Vec<EpisodeEntry>,
    /// Learning curves of the run folders named.
    pub runs: Vec<RunCurves>,
}

impl Page {
    /// An empty page of this build's format.
    pub fn new(title: String) -> Page {
        Page {
            format: PAGE_FORMAT,
            generator: format!("herd {}", env!("CARGO_PKG_VERSION")),
            title,
            episodes: Vec::new(),
            runs: Vec::new(),
        }
    }
}

/// The page as one self-contained HTML document.
pub fn render(page: &Page) -> String {
    let data = serde_json::to_string(page)
        .expect("a page is numbers and strings")
        .replace('<', "\\u003c");
    TEMPLATE
        .replace("{{TITLE}}", &html_escape(&page.title))
        .replace("/*{{CSS}}*/", CSS)
        .replace("/*{{JS}}*/", JS)
        .replace("{{DATA}}", &data)
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_cannot_close_its_script_element() {
        let mut page = Page::new("a <b> & c".into());
        page.episodes.push(EpisodeEntry {
            source: "</script><script>alert(1)</script>".into(),
            file: "x".into(),
            record: None,
            error: Some("bad".into()),
            candidates: Vec::new(),
            turn: false,
        });
        let html = render(&page);
        assert_eq!(
            html.matches("</script>").count(),
            html.matches("<script").count()
        );
        assert!(html.contains("<title>a &lt;b&gt; &amp; c</title>"));
        let start = html.find("id=\"herd-data\">").unwrap() + "id=\"herd-data\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        let back: serde_json::Value = serde_json::from_str(&html[start..end]).unwrap();
        assert_eq!(
            back["episodes"][0]["source"],
            "</script><script>alert(1)</script>"
        );
        assert_eq!(back["format"], PAGE_FORMAT);
    }
}
