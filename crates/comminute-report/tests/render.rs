//! End-to-end tests of the public API: charts to SVG and PNG, and the HTML report.

use comminute_report::{
    Block, Chart, HtmlTable, Report, ReportError, Section, Series, SeriesStyle, render_html, render_png, render_svg,
};
use proptest::prelude::*;

const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

fn psd_chart() -> Chart {
    let feed: Vec<(f64, f64)> = (0..12).map(|i| 0.05 * 2f64.powi(i)).map(|x| (x, (x / 100.0).powf(0.7))).collect();
    let product: Vec<(f64, f64)> =
        (0..12).map(|i| 0.05 * 2f64.powi(i)).map(|x| (x, (x / 5.0).powf(0.9).min(1.0))).collect();
    Chart::new("Cumulative passing", "Size [mm]", "Fraction passing [-]")
        .log_x()
        .log_y()
        .with_series(Series::line_markers("Feed PSD", feed))
        .with_series(Series::dashed("Product PSD", product))
}

/// The trimmed contents of the SVG's `<text>` elements.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim().to_string()))
        .collect()
}

/// Width and height from the IHDR chunk (bytes 16..24, big-endian).
fn png_size(png: &[u8]) -> (u32, u32) {
    assert!(png.len() > 24, "PNG too short: {} bytes", png.len());
    assert_eq!(&png[12..16], b"IHDR");
    let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
    (w, h)
}

#[test]
fn log_log_svg_has_title_legend_and_lines() {
    let svg = render_svg(&psd_chart(), 800, 500).unwrap();
    assert!(svg.contains("<svg"), "{svg}");
    assert!(svg.contains("Cumulative passing"));
    assert!(svg.contains("Feed PSD") && svg.contains("Product PSD"));
    assert!(svg.contains("<polyline") || svg.contains("<path"));
    assert!(svg.contains("Size [mm]") && svg.contains("Fraction passing [-]"));
    // Log tick labels at decades.
    let texts = svg_texts(&svg);
    for label in ["0.1", "1", "10", "100"] {
        assert!(texts.iter().any(|t| t == label), "no decade label {label} in {texts:?}");
    }
    // Colours of the first two palette entries.
    assert!(svg.contains("#0072B2") && svg.contains("#D55E00"), "palette colours missing");
}

#[test]
fn png_is_a_real_image_of_the_requested_size() {
    let png = render_png(&psd_chart(), 640, 400).unwrap();
    assert!(png.starts_with(PNG_SIGNATURE));
    assert_eq!(png_size(&png), (640, 400));
    // Something was drawn: not a tiny (blank-compressing) file.
    assert!(png.len() > 5_000, "PNG only {} bytes", png.len());
    let odd =
        render_png(&Chart::new("t", "", "").with_series(Series::line("", [(0.0, 1.0), (1.0, 2.0)])), 123, 77).unwrap();
    assert_eq!(png_size(&odd), (123, 77));
}

#[test]
fn no_data_errors_name_the_chart() {
    let nan = Chart::new("All NaN", "x", "y").with_series(Series::line("a", [(f64::NAN, 1.0), (2.0, f64::NAN)]));
    assert_eq!(render_svg(&nan, 400, 300), Err(ReportError::NoData("All NaN".into())));
    assert_eq!(render_png(&nan, 400, 300), Err(ReportError::NoData("All NaN".into())));

    let negative = Chart::new("Negative on log", "x", "y")
        .log_y()
        .with_series(Series::markers("a", [(1.0, -1.0), (2.0, -3.0), (3.0, 0.0)]));
    let err = render_svg(&negative, 400, 300).unwrap_err();
    assert_eq!(err, ReportError::NoData("Negative on log".into()));
    assert!(err.to_string().contains("Negative on log"));

    let empty = Chart::new("Empty", "x", "y");
    assert!(matches!(render_svg(&empty, 400, 300), Err(ReportError::NoData(_))));
}

#[test]
fn edge_cases_render() {
    // Single point, every style.
    for style in [SeriesStyle::Line, SeriesStyle::Markers, SeriesStyle::LineMarkers, SeriesStyle::Dashed] {
        let c = Chart::new("one", "x", "y").with_series(Series { label: "p".into(), points: vec![(1.0, 1.0)], style });
        render_svg(&c, 300, 200).unwrap();
        render_png(&c, 300, 200).unwrap();
    }
    // lo == hi explicit ranges, reversed range, and log axes.
    let c =
        Chart::new("flat", "x", "y").x_range(2.0, 2.0).y_range(5.0, 1.0).with_series(Series::line("", [(2.0, 3.0)]));
    render_svg(&c, 300, 200).unwrap();
    let c = Chart::new("log flat", "x", "y").log_x().log_y().with_series(Series::line("a", [(3.0, 3.0), (3.0, 3.0)]));
    render_svg(&c, 300, 200).unwrap();
    // Data far outside an explicit range is clipped, not drawn over the margins.
    let c = Chart::new("clip", "x", "y").y_range(0.0, 1.0).with_series(Series::line("a", [(0.0, 0.5), (1.0, 1e300)]));
    render_svg(&c, 300, 200).unwrap();
    // Sub-decade log range still gets tick labels.
    let c = Chart::new("narrow", "x", "y").log_x().with_series(Series::line("a", [(2.0, 1.0), (4.0, 2.0)]));
    let svg = render_svg(&c, 600, 400).unwrap();
    let texts = svg_texts(&svg);
    assert!(texts.iter().any(|t| t == "3"), "no tick label 3 on a 2..4 log axis: {texts:?}");
    // Extremes of f64.
    let extremes = [(5e-324, 1e308), (f64::MIN_POSITIVE, f64::MAX), (-f64::MAX, f64::MAX), (f64::MAX, -f64::MAX)];
    for (x_log, y_log) in [(false, false), (true, false), (false, true), (true, true)] {
        let mut c = Chart::new("extreme", "x", "y").with_series(Series::line_markers("a", extremes));
        (c.x_log, c.y_log) = (x_log, y_log);
        for (xr, yr) in
            [(None, None), (Some((5e-324, f64::MAX)), Some((1e-300, 1e300))), (None, Some((1.0, 1.0 + 1e-15)))]
        {
            (c.x_range, c.y_range) = (xr, yr);
            let _ = render_svg(&c, 200, 150);
            let _ = render_png(&c, 200, 150);
        }
        let _ = render_svg(&c.clone().x_range(-f64::MAX, f64::MAX), 200, 150);
    }
    // A bad explicit range or size is an error, not a panic.
    let c = Chart::new("bad", "x", "y").log_x().x_range(-1.0, 10.0).with_series(Series::line("a", [(1.0, 1.0)]));
    assert!(matches!(render_svg(&c, 300, 200), Err(ReportError::InvalidRange(_))));
    let ok = Chart::new("ok", "x", "y").with_series(Series::line("a", [(1.0, 1.0)]));
    assert!(matches!(render_png(&ok, 0, 200), Err(ReportError::InvalidSize(_))));
    assert!(matches!(render_svg(&ok, 100_000, 200), Err(ReportError::InvalidSize(_))));
}

#[test]
fn empty_labels_give_no_legend_entry_and_text_is_escaped() {
    let c = Chart::new("A <b> & \"c\"", "x", "y")
        .with_series(Series::line("", [(0.0, 0.0), (1.0, 1.0)]))
        .with_series(Series::markers("<labelled>", [(0.5, 0.5)]));
    let svg = render_svg(&c, 400, 300).unwrap();
    assert!(svg.contains("&lt;labelled&gt;") && !svg.contains("<labelled>"));
    assert!(svg.contains("A &lt;b&gt; &amp;"));
}

fn sample_report(svg: String) -> Report {
    Report {
        title: "Report <script>alert(1)</script>".into(),
        subtitle: "it's \"quoted\"".into(),
        sections: vec![
            Section {
                heading: "Size distributions".into(),
                paragraphs: vec!["Before <script>alert('x')</script> & after".into()],
                blocks: vec![Block::Figure {
                    svg: format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{svg}"),
                    caption: "PSD <1 mm>".into(),
                    png_file: Some("psd.png".into()),
                }],
            },
            Section {
                heading: "Results & tables".into(),
                paragraphs: vec![],
                blocks: vec![
                    Block::Table(HtmlTable {
                        caption: "P80".into(),
                        header: vec!["stream".into(), "P80 <mm>".into()],
                        rows: vec![vec!["feed".into(), "2.36".into()], vec!["product".into(), "0.48".into()]],
                    }),
                    Block::KeyValues(vec![("mill speed".into(), "0.75".into()), ("media".into(), "steel".into())]),
                    Block::Preformatted("[mill]\nname = \"<ball>\"\n".into()),
                ],
            },
        ],
    }
}

#[test]
fn html_is_escaped_self_contained_and_linked() {
    let svg = render_svg(&psd_chart(), 700, 450).unwrap();
    let html = render_html(&sample_report(svg.clone()));
    assert!(html.starts_with("<!DOCTYPE html>"));

    // Escaping.
    assert!(!html.contains("<script"), "unescaped script tag");
    assert!(html.contains("Before &lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; after"));
    assert!(html.contains("it&#39;s &quot;quoted&quot;"));
    assert!(html.contains("<pre>[mill]\nname = &quot;&lt;ball&gt;&quot;\n</pre>"));
    assert!(html.contains("<th scope=\"col\">P80 &lt;mm&gt;</th>"));
    assert!(html.contains("<td class=\"num\">2.36</td>"));

    // The SVG is inlined as is, without its XML declaration.
    assert!(html.contains(svg.trim()));
    assert!(!html.contains("<?xml"));
    assert!(html.contains("PSD &lt;1 mm&gt; [<a href=\"psd.png\">PNG</a>]"));

    // TOC anchors match section ids.
    let hrefs: Vec<&str> =
        html.match_indices("href=\"#").map(|(i, _)| &html[i + 7..]).map(|s| &s[..s.find('"').unwrap()]).collect();
    let ids: Vec<&str> = html
        .match_indices("<section id=\"")
        .map(|(i, _)| &html[i + 13..])
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    assert_eq!(hrefs.len(), 2);
    assert_eq!(hrefs, ids);
    assert_eq!(ids, ["sec-1-size-distributions", "sec-2-results-tables"]);

    // No external resources: the only URL is the SVG namespace.
    assert!(!html.contains("<link") && !html.contains("src=\"http") && !html.contains("@import"));
    let without_ns = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    assert!(!without_ns.contains("http://") && !without_ns.contains("https://"));
}

#[test]
fn html_does_not_link_absolute_png_paths() {
    let mut r = sample_report(String::from("<svg xmlns=\"http://www.w3.org/2000/svg\"></svg>"));
    if let Block::Figure { png_file, .. } = &mut r.sections[0].blocks[0] {
        *png_file = Some("https://example.com/x.png".into());
    }
    let html = render_html(&r);
    assert!(!html.contains("href=\"https"));
    let empty = render_html(&Report::default());
    assert!(empty.contains("<title></title>") && !empty.contains("<nav"));
}

fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1e3f64..1e3,
        2 => 1e-6f64..1e6,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => any::<f64>(),
        1 => Just(f64::MAX),
        1 => Just(f64::MIN_POSITIVE),
    ]
}

fn style() -> impl Strategy<Value = SeriesStyle> {
    prop_oneof![
        Just(SeriesStyle::Line),
        Just(SeriesStyle::Markers),
        Just(SeriesStyle::LineMarkers),
        Just(SeriesStyle::Dashed)
    ]
}

fn range() -> impl Strategy<Value = Option<(f64, f64)>> {
    prop_oneof![3 => Just(None), 1 => (coord(), coord()).prop_map(Some)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn rendering_never_panics(
        series in prop::collection::vec((prop::collection::vec((coord(), coord()), 0..20), style(), "[a-z<&]{0,6}"), 0..4),
        x_log in any::<bool>(),
        y_log in any::<bool>(),
        x_range in range(),
        y_range in range(),
        width in 64u32..400,
        height in 64u32..300,
    ) {
        let chart = Chart {
            title: "prop".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            x_log,
            y_log,
            x_range,
            y_range,
            series: series.into_iter().map(|(points, style, label)| Series { label, points, style }).collect(),
        };
        let drawable = chart.series.iter().flat_map(|s| &s.points).any(|&(x, y)| {
            x.is_finite() && y.is_finite() && (!x_log || x > 0.0) && (!y_log || y > 0.0)
        });
        match render_svg(&chart, width, height) {
            Ok(svg) => prop_assert!(svg.contains("<svg")),
            Err(ReportError::NoData(t)) => { prop_assert!(!drawable); prop_assert_eq!(t, "prop"); }
            Err(ReportError::InvalidRange(_)) => prop_assert!(x_range.is_some() || y_range.is_some()),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
        match render_png(&chart, width, height) {
            Ok(png) => prop_assert!(png.starts_with(PNG_SIGNATURE)),
            Err(ReportError::NoData(_) | ReportError::InvalidRange(_)) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}
