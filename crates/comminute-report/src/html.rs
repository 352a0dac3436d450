//! A self-contained HTML report: one document with inline CSS, no scripts and no external
//! resources, so it can be mailed or archived as a single file.

use std::fmt::Write as _;

/// A report: a title, an optional subtitle and a list of sections.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    /// Document title (`<title>` and the `<h1>`).
    pub title: String,
    /// Line under the title (e.g. the run and date); omitted when empty.
    pub subtitle: String,
    /// The sections, in order; each gets an entry in the table of contents.
    pub sections: Vec<Section>,
}

/// One section of a [`Report`]: a heading, paragraphs of text, then blocks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Section {
    /// Section heading (`<h2>`, and its table-of-contents entry).
    pub heading: String,
    /// Plain-text paragraphs (escaped; no markup).
    pub paragraphs: Vec<String>,
    /// Figures, tables and other content shown after the paragraphs.
    pub blocks: Vec<Block>,
}

/// A piece of content in a [`Section`].
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A chart: the SVG document is inlined as is (a leading `<?xml ...?>` declaration or
    /// `<!DOCTYPE ...>` is stripped), with an escaped caption.
    Figure {
        /// An SVG document, e.g. from [`crate::render_svg`]. Not escaped: it must be trusted.
        svg: String,
        /// Caption text under the figure.
        caption: String,
        /// A relative path to a PNG version, linked as "PNG" next to the caption. A value that
        /// is not a relative path (has a URL scheme, or starts with `/` or `\`) is not linked.
        png_file: Option<String>,
    },
    /// A table with a caption and a header row.
    Table(HtmlTable),
    /// Preformatted text (e.g. the input TOML) in a `<pre>`.
    Preformatted(String),
    /// A two-column table of names and values.
    KeyValues(Vec<(String, String)>),
}

/// A data table for [`Block::Table`]. Cells that parse as numbers are right-aligned.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HtmlTable {
    /// Caption above the table; omitted when empty.
    pub caption: String,
    /// Column headings; no header row when empty.
    pub header: Vec<String>,
    /// The rows of cells (rows may differ in length).
    pub rows: Vec<Vec<String>>,
}

/// Escapes `&`, `<`, `>`, `"` and `'` for use in HTML text and quoted attribute values.
///
/// ```
/// assert_eq!(comminute_report::escape_html(r#"<a href="x">&'"#), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
/// ```
pub fn escape_html(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + s.len() / 8);
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const CSS: &str = "\
body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;line-height:1.5;color:#1a1a1a;\
background:#fff;max-width:1100px;margin:0 auto;padding:1.5em 1.25em 4em}
header{border-bottom:2px solid #0072b2;margin-bottom:1.5em}
h1{margin:0 0 .2em;font-size:1.9em}
h2{margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:.2em}
.subtitle{margin:0 0 .8em;color:#555}
nav.toc{background:#f6f8fa;border:1px solid #ddd;border-radius:4px;padding:.6em 1.2em;display:inline-block}
nav.toc h2{margin:.2em 0;border:0;font-size:1.1em}
nav.toc ol{margin:.2em 0;padding-left:1.4em}
a{color:#0060a0}
figure{margin:1.5em auto;text-align:center}
figure .chart svg{max-width:100%;height:auto}
figcaption{font-size:.95em;color:#333;margin-top:.4em}
table{border-collapse:collapse;margin:1.2em auto;font-size:.95em}
caption{font-weight:600;padding:.3em;caption-side:top}
th,td{border:1px solid #bbb;padding:.3em .7em;vertical-align:top}
thead th{background:#eef3f8}
table.kv th{background:#f6f8fa;text-align:left;font-weight:600}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
tbody tr:nth-child(even) td{background:#fafafa}
pre{background:#f6f8fa;border:1px solid #ddd;border-radius:4px;padding:.8em 1em;overflow-x:auto;font-size:.9em;\
line-height:1.35}
";

/// Renders `report` as one self-contained HTML5 document.
///
/// All text is escaped; the SVG of a [`Block::Figure`] is inserted as is. Sections get ids
/// `sec-N-slug` that the table of contents links to. The document has inline CSS only: no
/// scripts, links, fonts or images from elsewhere.
///
/// ```
/// use comminute_report::{render_html, Block, Report, Section};
/// let report = Report {
///     title: "Run <1>".into(),
///     subtitle: String::new(),
///     sections: vec![Section {
///         heading: "Input".into(),
///         paragraphs: vec!["As read.".into()],
///         blocks: vec![Block::Preformatted("[mill]\nspeed = 0.75".into())],
///     }],
/// };
/// let html = render_html(&report);
/// assert!(html.contains("<title>Run &lt;1&gt;</title>"));
/// assert!(html.contains(r##"<a href="#sec-1-input">Input</a>"##));
/// ```
pub fn render_html(report: &Report) -> String {
    let mut h = String::with_capacity(
        4096 + report
            .sections
            .iter()
            .flat_map(|s| &s.blocks)
            .map(|b| if let Block::Figure { svg, .. } = b { svg.len() } else { 256 })
            .sum::<usize>(),
    );
    let title = escape_html(&report.title);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(h, "<title>{title}</title>");
    let _ = writeln!(h, "<style>\n{CSS}</style>\n</head>\n<body>");
    let _ = writeln!(h, "<header>\n<h1>{title}</h1>");
    if !report.subtitle.is_empty() {
        let _ = writeln!(h, "<p class=\"subtitle\">{}</p>", escape_html(&report.subtitle));
    }
    h.push_str("</header>\n");

    let ids: Vec<String> = report.sections.iter().enumerate().map(|(i, s)| section_id(i, &s.heading)).collect();
    if !report.sections.is_empty() {
        h.push_str("<nav class=\"toc\">\n<h2>Contents</h2>\n<ol>\n");
        for (s, id) in report.sections.iter().zip(&ids) {
            let _ = writeln!(h, "<li><a href=\"#{id}\">{}</a></li>", escape_html(&s.heading));
        }
        h.push_str("</ol>\n</nav>\n");
    }

    h.push_str("<main>\n");
    for (s, id) in report.sections.iter().zip(&ids) {
        let _ = writeln!(h, "<section id=\"{id}\">\n<h2>{}</h2>", escape_html(&s.heading));
        for p in &s.paragraphs {
            let _ = writeln!(h, "<p>{}</p>", escape_html(p));
        }
        for b in &s.blocks {
            write_block(&mut h, b);
        }
        h.push_str("</section>\n");
    }
    h.push_str("</main>\n</body>\n</html>\n");
    h
}

/// `sec-<n>-<slug>`: unique by position, readable, and made of `[a-z0-9-]` only.
fn section_id(index: usize, heading: &str) -> String {
    let mut slug = String::new();
    for c in heading.chars().flat_map(char::to_lowercase) {
        if c.is_ascii_alphanumeric() {
            slug.push(c);
        } else if !slug.is_empty() && !slug.ends_with('-') {
            slug.push('-');
        }
        if slug.len() >= 40 {
            break;
        }
    }
    let slug = slug.trim_end_matches('-');
    if slug.is_empty() { format!("sec-{}", index + 1) } else { format!("sec-{}-{slug}", index + 1) }
}

/// The SVG with a leading XML declaration and doctype removed.
fn strip_svg_prolog(svg: &str) -> &str {
    let mut s = svg.trim_start_matches('\u{feff}').trim_start();
    for opener in ["<?xml", "<!DOCTYPE", "<!doctype"] {
        if s.starts_with(opener)
            && let Some(end) = s.find('>')
        {
            s = s[end + 1..].trim_start();
        }
    }
    s
}

/// A path that a browser resolves next to the report: no scheme, not absolute.
fn is_relative_path(p: &str) -> bool {
    let scheme = p.split(['/', '?', '#']).next().is_some_and(|first| first.contains(':'));
    !p.is_empty() && !scheme && !p.starts_with('/') && !p.starts_with('\\')
}

fn is_number(cell: &str) -> bool {
    let t = cell.trim();
    !t.is_empty() && (t.parse::<f64>().is_ok() || matches!(t, "NaN" | "inf" | "-inf"))
}

fn write_block(h: &mut String, block: &Block) {
    match block {
        Block::Figure { svg, caption, png_file } => {
            h.push_str("<figure>\n<div class=\"chart\">\n");
            h.push_str(strip_svg_prolog(svg));
            if !h.ends_with('\n') {
                h.push('\n');
            }
            h.push_str("</div>\n");
            let png = png_file.as_deref().map(|f| {
                if is_relative_path(f) {
                    format!("<a href=\"{}\">PNG</a>", escape_html(f))
                } else {
                    format!("PNG: {}", escape_html(f))
                }
            });
            match (caption.is_empty(), png) {
                (true, None) => {}
                (false, None) => {
                    let _ = writeln!(h, "<figcaption>{}</figcaption>", escape_html(caption));
                }
                (true, Some(link)) => {
                    let _ = writeln!(h, "<figcaption>[{link}]</figcaption>");
                }
                (false, Some(link)) => {
                    let _ = writeln!(h, "<figcaption>{} [{link}]</figcaption>", escape_html(caption));
                }
            }
            h.push_str("</figure>\n");
        }
        Block::Table(t) => {
            h.push_str("<table>\n");
            if !t.caption.is_empty() {
                let _ = writeln!(h, "<caption>{}</caption>", escape_html(&t.caption));
            }
            if !t.header.is_empty() {
                h.push_str("<thead><tr>");
                for c in &t.header {
                    let _ = write!(h, "<th scope=\"col\">{}</th>", escape_html(c));
                }
                h.push_str("</tr></thead>\n");
            }
            h.push_str("<tbody>\n");
            for row in &t.rows {
                h.push_str("<tr>");
                for c in row {
                    let class = if is_number(c) { " class=\"num\"" } else { "" };
                    let _ = write!(h, "<td{class}>{}</td>", escape_html(c));
                }
                h.push_str("</tr>\n");
            }
            h.push_str("</tbody>\n</table>\n");
        }
        Block::Preformatted(text) => {
            let _ = writeln!(h, "<pre>{}</pre>", escape_html(text));
        }
        Block::KeyValues(pairs) => {
            h.push_str("<table class=\"kv\">\n<tbody>\n");
            for (k, v) in pairs {
                let class = if is_number(v) { " class=\"num\"" } else { "" };
                let _ =
                    writeln!(h, "<tr><th scope=\"row\">{}</th><td{class}>{}</td></tr>", escape_html(k), escape_html(v));
            }
            h.push_str("</tbody>\n</table>\n");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_safe_and_unique() {
        assert_eq!(section_id(0, "Size distribution (PSD)"), "sec-1-size-distribution-psd");
        assert_eq!(section_id(1, "Size distribution (PSD)"), "sec-2-size-distribution-psd");
        assert_eq!(section_id(2, "<>"), "sec-3");
        assert_eq!(section_id(3, "Ünïcode"), "sec-4-n-code");
    }

    #[test]
    fn prolog_is_stripped() {
        assert_eq!(strip_svg_prolog("<?xml version=\"1.0\"?>\n<svg/>"), "<svg/>");
        assert_eq!(strip_svg_prolog("<svg/>"), "<svg/>");
    }

    #[test]
    fn relative_paths() {
        assert!(is_relative_path("figs/psd.png"));
        assert!(is_relative_path("psd 1.png"));
        assert!(!is_relative_path("https://example.com/x.png"));
        assert!(!is_relative_path("javascript:alert(1)"));
        assert!(!is_relative_path("/etc/x.png"));
        assert!(!is_relative_path(""));
    }
}
